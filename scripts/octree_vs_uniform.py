#!/usr/bin/env python3
"""The octree against the uniform grid at the same triangle count.

For every shared mesh of 12,000 triangles or more, at 3,000 triangles and at
1% of the input: `quadcell simplify --measure` with the uniform grid
(--tolerance 0.01) and with --octree (within 1% as always), and whether the
octree's mean and max two-sided error are both lower. Prints one row per
case, then the tally.

usage: scripts/octree_vs_uniform.py QUADCELL_BINARY [SHARED_DATA_DIR] [extra octree options...]
"""
import json, os, subprocess, sys, tempfile

q = sys.argv[1]
data = sys.argv[2] if len(sys.argv) > 2 else os.path.join(os.path.dirname(__file__), '..', '..', 'shared', 'data')
extra = sys.argv[3:]
tmp = tempfile.mkdtemp()


def run(mesh, target, args):
    out = os.path.join(tmp, 'out.ply')
    stats = out + '.json'
    r = subprocess.run([q, 'simplify', mesh, out, '--target-triangles', str(target), '--measure', '--stats', stats,
                        '-q', '--no-attributes'] + args, capture_output=True, text=True)
    if r.returncode:
        sys.exit(f'{mesh}: {r.stderr.strip()}')
    j = json.load(open(stats))
    e = j['error']
    return j['output']['triangles'], e['mean_relative'] * 100, e['hausdorff_relative'] * 100, j['seconds']['simplify']


wins = cases = 0
for name in sorted(os.listdir(data)):
    path = os.path.join(data, name)
    info = subprocess.run([q, 'info', path, '--json'], capture_output=True, text=True)
    if info.returncode:
        continue  # not a mesh (README, licences)
    n = json.loads(info.stdout)['triangles']
    if n < 12000:
        continue
    for target in (3000, n // 100):
        u = run(path, target, ['--tolerance', '0.01'])
        o = run(path, target, ['--octree'] + extra)
        both = o[1] < u[1] and o[2] < u[2]
        wins += both
        cases += 1
        print(f'| {name} | {target} | {u[0]}: {u[1]:.4f}% / {u[2]:.3f}% | {o[0]}: {o[1]:.4f}% / {o[2]:.3f}% | '
              f'{"yes" if both else "**no**"} | {o[3]:.1f} s | {u[3]:.2f} s |', flush=True)
print(f'octree lower on both in {wins} of {cases} cases')
