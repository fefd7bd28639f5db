# The paper's Sec. 6.4 claims, checked on the in-process reproduction of Sec. 6.3.
if(TARGET tclf_paper_sim)
  tclf_add_gtest(test_paper_claims.cpp LINKLIBS tclf::paper_sim LABELS tools)
endif()

# End to end: the program writes metrics.json and the CSVs, and the plot script turns them into
# the two figures (native builds with Debian's python3 + numpy + matplotlib only).
if(TARGET tclf-reproduce-paper AND NOT CMAKE_CROSSCOMPILING AND EXISTS /usr/bin/python3)
  set(paper_out ${CMAKE_CURRENT_BINARY_DIR}/paper_figures_smoke)
  add_test(NAME paper_figures_smoke
           COMMAND /bin/sh -c "rm -rf '${paper_out}' && '$<TARGET_FILE:tclf-reproduce-paper>' --out '${paper_out}' && /usr/bin/python3 '${PROJECT_SOURCE_DIR}/tools/plots/paper_figures.py' '${paper_out}' && test -s '${paper_out}/fig2_proposed.png' && test -s '${paper_out}/fig3_comparison.png' && test -s '${paper_out}/metrics.json' && test -s '${paper_out}/e3_negative/metrics.json'")
  set_tests_properties(paper_figures_smoke PROPERTIES LABELS tools TIMEOUT 300)
  # The scenario comes from the command line, and metrics.json says which e(0) ran.
  set(paper_cli_out ${CMAKE_CURRENT_BINARY_DIR}/paper_cli_e0)
  add_test(NAME paper_cli_e0
           COMMAND /bin/sh -c "rm -rf '${paper_cli_out}' && '$<TARGET_FILE:tclf-reproduce-paper>' --out '${paper_cli_out}' --e0 3,2,-pi/3 --T 0.5 --dt 0.002 --controller proposed && grep -q '\"e0\": \\[3.0, 2.0, -1.0471975511965976\\], \"x0\": \\[3.0, 0.0, -1.0471975511965976\\]' '${paper_cli_out}/metrics.json' && grep -q '\"T\": 0.5' '${paper_cli_out}/metrics.json' && test -s '${paper_cli_out}/proposed.csv' && test ! -e '${paper_cli_out}/sontag.csv' && test ! -e '${paper_cli_out}/e3_negative'")
  set_tests_properties(paper_cli_e0 PROPERTIES LABELS tools TIMEOUT 60)
endif()

# bench and region: smoke tests that the benchmark comparison and the region estimate run briefly
# and write what they promise (the benchmarks themselves are not tests).
if(TARGET tclf-bench-compare)
  tclf_add_gtest(test_bench_smoke.cpp LINKLIBS tclf_bench_scenarios tclf_nmpc LABELS tools)
  target_compile_definitions(test_bench_smoke
                             PRIVATE TCLF_BENCH_COMPARE_EXE="$<TARGET_FILE:tclf-bench-compare>")
endif()
if(TARGET tclf-estimate-region)
  tclf_add_gtest(test_region.cpp LINKLIBS tclf_region tclf_bench_scenarios LABELS tools)
  target_compile_definitions(test_region
                             PRIVATE TCLF_ESTIMATE_REGION_EXE="$<TARGET_FILE:tclf-estimate-region>")
endif()

# --- loop latency and SIL speed: smoke tests that the programs run briefly and write their JSON
# (tools/bench/loop_latency, tools/bench/sil_speed); no timing is asserted ---
if(TARGET tclf-loop-latency)
  tclf_add_gtest(test_loop_latency_smoke.cpp LABELS tools TIMEOUT 120)
  target_compile_definitions(test_loop_latency_smoke PRIVATE
                             TCLF_LOOP_LATENCY_EXE="$<TARGET_FILE:tclf-loop-latency>"
                             TCLF_SMOKE_OUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
endif()
if(TARGET tclf-sil-speed)
  tclf_add_gtest(test_sil_speed_smoke.cpp LABELS tools TIMEOUT 300)
  target_compile_definitions(test_sil_speed_smoke PRIVATE
                             TCLF_SIL_SPEED_EXE="$<TARGET_FILE:tclf-sil-speed>"
                             TCLF_SMOKE_OUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
endif()

# tools/with-vcan's choice of a way to a vcan0 (host, uml, uml-shim, qemu), with fake guests, on
# any CPU; and the vcan stage's refusal of skipped vcan tests (host shell scripts: native only).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME test_with_vcan COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/test_with_vcan.sh
                                       ${PROJECT_BINARY_DIR})
  set_tests_properties(test_with_vcan PROPERTIES LABELS tools TIMEOUT 120 FAIL_REGULAR_EXPRESSION "FAIL - ")
endif()
