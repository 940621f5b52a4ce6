# The quadric edge collapse (host/collapse/): small hand-built meshes with
# exact expectations and the armadillo to 10% (label cpu).
qc_add_test(test_collapse LABELS cpu SOURCES collapse_test.cpp)
