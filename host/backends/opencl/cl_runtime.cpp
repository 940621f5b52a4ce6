#include "opencl/cl_runtime.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <sstream>

#include "backends/cache_entry.h"
#include "backends/device_sizing.h"
#include "backends/embedded_files.h"

namespace qc::ocl {
namespace {

std::string platform_string(cl_platform_id p, cl_platform_info what) {
  size_t n = 0;
  if (clGetPlatformInfo(p, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return "";
  std::string s(n, '\0');
  clGetPlatformInfo(p, what, n, s.data(), nullptr);
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return s;
}
std::string device_string(cl_device_id d, cl_device_info what) {
  size_t n = 0;
  if (clGetDeviceInfo(d, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return "";
  std::string s(n, '\0');
  clGetDeviceInfo(d, what, n, s.data(), nullptr);
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return s;
}
template <typename T>
T device_value(cl_device_id d, cl_device_info what) {
  T v{};
  clGetDeviceInfo(d, what, sizeof v, &v, nullptr);
  return v;
}

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

uint64_t fnv1a(uint64_t h, const std::string& s) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  h ^= 0xff;  // separator, so ("ab","c") and ("a","bc") differ
  h *= 0x100000001b3ull;
  return h;
}

std::string one_line(std::string s, size_t limit) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ' || s.back() == '\0')) s.pop_back();
  std::string out;
  for (char c : s) {
    if (c == '\n') {
      out += " | ";
    } else if (c != '\r') {
      out += c;
    }
  }
  if (out.size() > limit) out = out.substr(0, limit) + " ...";
  return out;
}

}  // namespace

const char* error_name(cl_int err) {
  switch (err) {
    case CL_SUCCESS:
      return "CL_SUCCESS";
    case CL_DEVICE_NOT_FOUND:
      return "CL_DEVICE_NOT_FOUND";
    case CL_DEVICE_NOT_AVAILABLE:
      return "CL_DEVICE_NOT_AVAILABLE";
    case CL_COMPILER_NOT_AVAILABLE:
      return "CL_COMPILER_NOT_AVAILABLE";
    case CL_MEM_OBJECT_ALLOCATION_FAILURE:
      return "CL_MEM_OBJECT_ALLOCATION_FAILURE";
    case CL_OUT_OF_RESOURCES:
      return "CL_OUT_OF_RESOURCES";
    case CL_OUT_OF_HOST_MEMORY:
      return "CL_OUT_OF_HOST_MEMORY";
    case CL_PROFILING_INFO_NOT_AVAILABLE:
      return "CL_PROFILING_INFO_NOT_AVAILABLE";
    case CL_BUILD_PROGRAM_FAILURE:
      return "CL_BUILD_PROGRAM_FAILURE";
    case CL_INVALID_VALUE:
      return "CL_INVALID_VALUE";
    case CL_INVALID_PLATFORM:
      return "CL_INVALID_PLATFORM";
    case CL_INVALID_DEVICE:
      return "CL_INVALID_DEVICE";
    case CL_INVALID_CONTEXT:
      return "CL_INVALID_CONTEXT";
    case CL_INVALID_COMMAND_QUEUE:
      return "CL_INVALID_COMMAND_QUEUE";
    case CL_INVALID_HOST_PTR:
      return "CL_INVALID_HOST_PTR";
    case CL_INVALID_MEM_OBJECT:
      return "CL_INVALID_MEM_OBJECT";
    case CL_INVALID_BINARY:
      return "CL_INVALID_BINARY";
    case CL_INVALID_BUILD_OPTIONS:
      return "CL_INVALID_BUILD_OPTIONS";
    case CL_INVALID_PROGRAM:
      return "CL_INVALID_PROGRAM";
    case CL_INVALID_KERNEL_NAME:
      return "CL_INVALID_KERNEL_NAME";
    case CL_INVALID_KERNEL:
      return "CL_INVALID_KERNEL";
    case CL_INVALID_ARG_INDEX:
      return "CL_INVALID_ARG_INDEX";
    case CL_INVALID_ARG_VALUE:
      return "CL_INVALID_ARG_VALUE";
    case CL_INVALID_ARG_SIZE:
      return "CL_INVALID_ARG_SIZE";
    case CL_INVALID_KERNEL_ARGS:
      return "CL_INVALID_KERNEL_ARGS";
    case CL_INVALID_WORK_GROUP_SIZE:
      return "CL_INVALID_WORK_GROUP_SIZE";
    case CL_INVALID_GLOBAL_WORK_SIZE:
      return "CL_INVALID_GLOBAL_WORK_SIZE";
    case CL_INVALID_BUFFER_SIZE:
      return "CL_INVALID_BUFFER_SIZE";
    case CL_INVALID_EVENT:
      return "CL_INVALID_EVENT";
    case -1001:
      return "CL_PLATFORM_NOT_FOUND_KHR";
    default:
      return "CL error";
  }
}

Status cl_error(const std::string& what, cl_int err) {
  return Status::error(StatusCode::kBackendError, "opencl: " + what + ": " + error_name(err) +
                                                      " (" + std::to_string(err) + ")");
}

bool DeviceInfo::has(const char* extension) const {
  std::istringstream in(extensions);
  std::string e;
  while (in >> e)
    if (e == extension) return true;
  return false;
}

std::string DeviceInfo::type_name() const {
  if (type & CL_DEVICE_TYPE_GPU) return "GPU";
  if (type & CL_DEVICE_TYPE_CPU) return "CPU";
  if (type & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  return "other";
}

Status list_devices(std::vector<DeviceInfo>* out) {
  out->clear();
  cl_uint np = 0;
  cl_int err = clGetPlatformIDs(0, nullptr, &np);
  if (err == -1001 /* CL_PLATFORM_NOT_FOUND_KHR */ || (err == CL_SUCCESS && np == 0))
    return Status::error(StatusCode::kBackendError,
                         "no OpenCL platform found (install an ICD such as pocl-opencl-icd)");
  if (err != CL_SUCCESS) return cl_error("clGetPlatformIDs", err);
  std::vector<cl_platform_id> platforms(np);
  clGetPlatformIDs(np, platforms.data(), nullptr);
  int index = 0;
  for (cl_platform_id p : platforms) {
    cl_uint nd = 0;
    if (clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, 0, nullptr, &nd) != CL_SUCCESS || nd == 0) continue;
    std::vector<cl_device_id> devices(nd);
    clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, nd, devices.data(), nullptr);
    for (cl_device_id d : devices) {
      DeviceInfo i;
      i.platform = p;
      i.device = d;
      i.index = index++;
      i.platform_name = platform_string(p, CL_PLATFORM_NAME);
      i.platform_version = platform_string(p, CL_PLATFORM_VERSION);
      i.name = device_string(d, CL_DEVICE_NAME);
      i.vendor = device_string(d, CL_DEVICE_VENDOR);
      i.version = device_string(d, CL_DEVICE_VERSION);
      i.driver_version = device_string(d, CL_DRIVER_VERSION);
      i.c_version = device_string(d, CL_DEVICE_OPENCL_C_VERSION);
      i.extensions = device_string(d, CL_DEVICE_EXTENSIONS);
      i.type = device_value<cl_device_type>(d, CL_DEVICE_TYPE);
      i.compute_units = device_value<cl_uint>(d, CL_DEVICE_MAX_COMPUTE_UNITS);
      i.max_alloc = device_value<cl_ulong>(d, CL_DEVICE_MAX_MEM_ALLOC_SIZE);
      i.global_mem = device_value<cl_ulong>(d, CL_DEVICE_GLOBAL_MEM_SIZE);
      i.local_mem = device_value<cl_ulong>(d, CL_DEVICE_LOCAL_MEM_SIZE);
      i.max_work_group = device_value<size_t>(d, CL_DEVICE_MAX_WORK_GROUP_SIZE);
      i.available = device_value<cl_bool>(d, CL_DEVICE_AVAILABLE);
      i.compiler_available = device_value<cl_bool>(d, CL_DEVICE_COMPILER_AVAILABLE);
      out->push_back(std::move(i));
    }
  }
  if (out->empty())
    return Status::error(StatusCode::kBackendError,
                         "no OpenCL device found on " + std::to_string(np) + " platform(s)");
  return Status::success();
}

std::string unusable_reason(const DeviceInfo& d) {
  if (!d.available) return "device is not available";
  if (!d.compiler_available) return "device has no OpenCL C compiler";
  std::string missing;
  for (const char* e :
       {"cl_khr_fp64", "cl_khr_int64_base_atomics", "cl_khr_int64_extended_atomics"})
    if (!d.has(e)) missing += std::string(missing.empty() ? "" : ", ") + e;
  if (!missing.empty()) return "device lacks " + missing;
  return "";
}

Status select_device(const std::string& spec, DeviceInfo* out) {
  std::vector<DeviceInfo> devices;
  if (Status s = list_devices(&devices); !s.ok()) return s;
  const DeviceInfo* pick = nullptr;
  if (spec.empty()) {
    for (const DeviceInfo& d : devices)
      if ((d.type & CL_DEVICE_TYPE_GPU) && unusable_reason(d).empty()) {
        pick = &d;
        break;
      }
    // No GPU: the usable device with the most compute units (PoCL's
    // pthread device before its single-threaded basic one, whatever the order).
    if (!pick)
      for (const DeviceInfo& d : devices)
        if (unusable_reason(d).empty() && (!pick || d.compute_units > pick->compute_units))
          pick = &d;
    if (!pick) pick = &devices.front();
  } else if (std::all_of(spec.begin(), spec.end(),
                         [](char c) { return std::isdigit(static_cast<unsigned char>(c)); })) {
    const long n = std::strtol(spec.c_str(), nullptr, 10);
    if (n < 0 || size_t(n) >= devices.size())
      return Status::error(StatusCode::kInvalidArgument, "opencl: no device " + spec + " (" +
                                                             std::to_string(devices.size()) +
                                                             " found; see `quadcell devices`)");
    pick = &devices[size_t(n)];
  } else {
    const std::string want = lower(spec);
    for (const DeviceInfo& d : devices)
      if (lower(d.name).find(want) != std::string::npos) {
        pick = &d;
        break;
      }
    if (!pick)
      for (const DeviceInfo& d : devices)
        if (lower(d.platform_name).find(want) != std::string::npos) {
          pick = &d;
          break;
        }
    if (!pick)
      return Status::error(StatusCode::kInvalidArgument,
                           "opencl: no device matches '" + spec + "' (see `quadcell devices`)");
  }
  if (std::string why = unusable_reason(*pick); !why.empty())
    return Status::error(StatusCode::kUnsupported, "opencl: device " + std::to_string(pick->index) +
                                                       " (" + pick->name +
                                                       ") cannot run quadcell: " + why);
  *out = *pick;
  return Status::success();
}

// --- embedded files and includes ----------------------------------------------

const std::string* embedded_file(const std::string& name) {
  static const std::map<std::string, std::string> files = [] {
    std::map<std::string, std::string> m;
    for (size_t i = 0; i < kEmbeddedFileCount; ++i)
      m[kEmbeddedFiles[i].name] = std::string(reinterpret_cast<const char*>(kEmbeddedFiles[i].data),
                                              kEmbeddedFiles[i].size);
    return m;
  }();
  auto it = files.find(name);
  return it == files.end() ? nullptr : &it->second;
}

namespace {
Status splice(const std::string& file_name, const std::string& source, int depth,
              std::vector<std::string>* seen, std::string* out) {
  if (depth > 8)
    return Status::error(StatusCode::kBackendError,
                         "opencl: " + file_name + ": includes nest too deep");
  std::istringstream in(source);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    size_t p = line.find_first_not_of(" \t");
    if (p != std::string::npos && line.compare(p, 8, "#include") == 0) {
      const size_t q0 = line.find('"', p),
                   q1 = q0 == std::string::npos ? q0 : line.find('"', q0 + 1);
      if (q0 != std::string::npos && q1 != std::string::npos) {
        const std::string inc = line.substr(q0 + 1, q1 - q0 - 1);
        const std::string* text = embedded_file(inc);
        if (!text)
          return Status::error(StatusCode::kBackendError,
                               "opencl: " + file_name + ":" + std::to_string(number) +
                                   ": include \"" + inc + "\" is not an embedded file");
        if (std::find(seen->begin(), seen->end(), inc) == seen->end()) {
          seen->push_back(inc);
          *out += "#line 1 \"" + inc + "\"\n";
          if (Status s = splice(inc, *text, depth + 1, seen, out); !s.ok()) return s;
        }
        *out += "#line " + std::to_string(number + 1) + " \"" + file_name + "\"\n";
        continue;
      }
    }
    *out += line;
    *out += '\n';
  }
  return Status::success();
}
}  // namespace

Status resolve_includes(const std::string& file_name, const std::string& source, std::string* out) {
  out->clear();
  std::vector<std::string> seen;
  *out += "#line 1 \"" + file_name + "\"\n";
  return splice(file_name, source, 0, &seen, out);
}

std::string binary_cache_dir() {
  const char* off = std::getenv("QUADCELL_CL_CACHE");
  if (off && std::string(off) == "0") return "";
  if (const char* d = std::getenv("QUADCELL_CL_CACHE_DIR"); d && *d) return d;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::string(x) + "/quadcell";
  if (const char* h = std::getenv("HOME"); h && *h) return std::string(h) + "/.cache/quadcell";
  return "";
}

// --- runtime ------------------------------------------------------------------

// No fast-math, correctly rounded float division and sqrt: the per-triangle
// maths must round as the C++ reference does (kernels also set FP_CONTRACT OFF).
const char* Runtime::kBuildOptions = "-cl-fp32-correctly-rounded-divide-sqrt -cl-std=CL1.2";

Status Runtime::shared(const std::string& spec, Runtime** out) {
  static std::mutex m;
  // Never destroyed: releasing cl objects from static destructors races the
  // ICD loader's own teardown at exit.
  static auto* runtimes = new std::map<std::string, Runtime*>();
  std::lock_guard<std::mutex> lock(m);
  if (auto it = runtimes->find(spec); it != runtimes->end()) {
    *out = it->second;
    return Status::success();
  }
  const auto t0 = Clock::now();
  std::unique_ptr<Runtime> rt(new Runtime());
  if (Status s = select_device(spec, &rt->device_); !s.ok()) return s;
  cl_int err = CL_SUCCESS;
  const cl_context_properties props[] = {
      CL_CONTEXT_PLATFORM, reinterpret_cast<cl_context_properties>(rt->device_.platform), 0};
  rt->context_.reset(clCreateContext(props, 1, &rt->device_.device, nullptr, nullptr, &err));
  if (err != CL_SUCCESS) return cl_error("clCreateContext on " + rt->device_.name, err);
  rt->queue_.reset(clCreateCommandQueue(rt->context_.get(), rt->device_.device,
                                        CL_QUEUE_PROFILING_ENABLE, &err));
  if (err != CL_SUCCESS) return cl_error("clCreateCommandQueue on " + rt->device_.name, err);
  rt->setup_seconds_ = seconds_since(t0);
  Runtime* raw = rt.release();
  (*runtimes)[spec] = raw;
  *out = raw;
  return Status::success();
}

std::vector<std::pair<std::string, BuildTiming>> Runtime::build_timings() const { return timings_; }

Status Runtime::program(const std::string& file_name, cl_program* out) {
  for (auto& [name, p] : programs_)
    if (name == file_name) {
      *out = p.get();
      return Status::success();
    }
  const std::string* text = embedded_file(file_name);
  if (!text)
    return Status::error(StatusCode::kBackendError, "opencl: no embedded kernel file " + file_name);
  Program p;
  BuildTiming t;
  if (Status s = build(file_name, *text, &p, &t); !s.ok()) return s;
  setup_seconds_ += t.seconds;
  timings_.emplace_back(file_name, t);
  *out = p.get();
  programs_.emplace_back(file_name, std::move(p));
  return Status::success();
}

Status Runtime::build(const std::string& file_name, const std::string& raw_source, Program* out,
                      BuildTiming* timing) {
  const auto t0 = Clock::now();
  std::string source;
  if (Status s = resolve_includes(file_name, raw_source, &source); !s.ok()) return s;
  const cl_device_id dev = device_.device;
  cl_int err = CL_SUCCESS;

  // The binary cache: one entry per source, options, platform, device and
  // driver. The file name hashes them; the entry's identity spells them
  // out and is compared in full, so a name collision or a file copied from
  // another machine is a miss rather than a foreign binary.
  const std::string dir = binary_cache_dir();
  uint64_t h = 0xcbf29ce484222325ull;
  for (const std::string* s : {&source, &device_.platform_name, &device_.platform_version,
                               &device_.name, &device_.version, &device_.driver_version})
    h = fnv1a(h, *s);
  h = fnv1a(h, kBuildOptions);
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  std::string stem = file_name;
  if (const size_t dot = stem.rfind('.'); dot != std::string::npos) stem.resize(dot);
  // Not ".bin", the name of the unwrapped binaries earlier versions wrote
  // and read: those versions hand whatever is there to the driver.
  const std::string cache_path = dir.empty() ? "" : dir + "/" + stem + "-" + hex + ".qcc";
  const std::string identity =
      "opencl program binary\nplatform: " + device_.platform_name +
      "\nplatform version: " + device_.platform_version + "\ndevice: " + device_.name +
      "\ndevice version: " + device_.version + "\ndriver: " + device_.driver_version +
      "\noptions: " + kBuildOptions + "\nkey: " + hex + "\n";

  std::string bin;
  if (!cache_path.empty() && read_cache_entry(cache_path, identity, &bin) && !bin.empty()) {
    const size_t len = bin.size();
    const unsigned char* ptr = reinterpret_cast<const unsigned char*>(bin.data());
    cl_int bin_status = CL_SUCCESS;
    Program p(clCreateProgramWithBinary(context_.get(), 1, &dev, &len, &ptr, &bin_status, &err));
    if (err == CL_SUCCESS && bin_status == CL_SUCCESS &&
        clBuildProgram(p.get(), 1, &dev, kBuildOptions, nullptr, nullptr) == CL_SUCCESS) {
      *out = std::move(p);
      if (timing) *timing = {seconds_since(t0), true};
      return Status::success();
    }
  }
  // No entry, one that does not verify, or a binary the driver refuses:
  // build from source and write the entry over whatever was there.

  const char* src = source.c_str();
  const size_t src_len = source.size();
  Program p(clCreateProgramWithSource(context_.get(), 1, &src, &src_len, &err));
  if (err != CL_SUCCESS) return cl_error("clCreateProgramWithSource(" + file_name + ")", err);
  err = clBuildProgram(p.get(), 1, &dev, kBuildOptions, nullptr, nullptr);
  if (err != CL_SUCCESS) {
    size_t n = 0;
    clGetProgramBuildInfo(p.get(), dev, CL_PROGRAM_BUILD_LOG, 0, nullptr, &n);
    std::string log(n, '\0');
    if (n) clGetProgramBuildInfo(p.get(), dev, CL_PROGRAM_BUILD_LOG, n, log.data(), nullptr);
    return Status::error(StatusCode::kBackendError,
                         "opencl: kernel " + file_name + " failed to build on " + device_.name +
                             " (" + error_name(err) + "): " + one_line(log, 4000));
  }
  if (!cache_path.empty()) {
    size_t bin_size = 0;
    if (clGetProgramInfo(p.get(), CL_PROGRAM_BINARY_SIZES, sizeof bin_size, &bin_size, nullptr) ==
            CL_SUCCESS &&
        bin_size > 0) {
      bin.assign(bin_size, '\0');
      unsigned char* ptr = reinterpret_cast<unsigned char*>(bin.data());
      if (clGetProgramInfo(p.get(), CL_PROGRAM_BINARIES, sizeof ptr, &ptr, nullptr) == CL_SUCCESS)
        // A cache that cannot be written is only a slower next start.
        (void)write_cache_entry(cache_path, identity, bin);
    }
  }
  *out = std::move(p);
  if (timing) *timing = {seconds_since(t0), false};
  return Status::success();
}

}  // namespace qc::ocl
