// The clustering library alone: no measurement layer, so no Embree. It
// reads and simplifies a mesh (uniform grid and octree), and the one option
// that measures, the octree's cut refinement, is a clear kUnsupported.
#include <gtest/gtest.h>
#include <quadcell/quadcell.h>

#include <fstream>
#include <string>

namespace qc {
namespace {

const std::string kMesh = std::string(QUADCELL_REPO_DATA) + "/cgal_fandisk.off";

TEST(CoreOnly, NoEmbreeIsLoaded) {
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) EXPECT_EQ(line.find("embree"), std::string::npos) << line;
}

TEST(CoreOnly, SimplifiesAMesh) {
  Mesh in, out;
  ASSERT_TRUE(read_mesh(kMesh, &in).ok());
  SimplifyOptions o;
  o.target_triangles = in.triangle_count() / 10;
  SimplifyStats s;
  const Status st = simplify(in, o, &out, &s);
  ASSERT_TRUE(st.ok()) << st.message;
  EXPECT_TRUE(s.target_met) << s.target_note;
  EXPECT_NEAR(double(out.triangle_count()), double(o.target_triangles),
              0.05 * double(o.target_triangles));
}

TEST(CoreOnly, OctreeWithoutRefinementWorks) {
  Mesh in, out;
  ASSERT_TRUE(read_mesh(kMesh, &in).ok());
  SimplifyOptions o;
  o.octree = true;
  o.octree_refine = 0;
  o.target_triangles = in.triangle_count() / 10;
  const Status st = simplify(in, o, &out, nullptr);
  ASSERT_TRUE(st.ok()) << st.message;
  EXPECT_GT(out.triangle_count(), 0u);
}

TEST(CoreOnly, MeasuredRefinementIsUnsupportedAndSaysWhatIsMissing) {
  Mesh in, out;
  ASSERT_TRUE(read_mesh(kMesh, &in).ok());
  SimplifyOptions o;
  o.octree = true;
  o.target_triangles = in.triangle_count() / 10;  // refinement on by default
  const Status st = simplify(in, o, &out, nullptr);
  EXPECT_EQ(st.code, StatusCode::kUnsupported) << st.message;
  EXPECT_NE(st.message.find("octree_refine"), std::string::npos) << st.message;
  EXPECT_NE(st.message.find("quadcell_measure"), std::string::npos) << st.message;
  EXPECT_EQ(st.message.find('\n'), std::string::npos) << st.message;
}

}  // namespace
}  // namespace qc
