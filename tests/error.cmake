# Error measurement and pictures (host/measure and host/render, Embree): analytic distances,
# pixel facts of renders, and the measure / render / compare commands.
qc_add_test(test_measure LABELS error SOURCES measure_test.cpp)
target_link_libraries(test_measure PRIVATE quadcell_render)
qc_add_test(test_render LABELS error SOURCES render_test.cpp)
target_link_libraries(test_render PRIVATE quadcell_render)
qc_add_test(test_error_cli LABELS error SOURCES error_cli_test.cpp)
