# The paper's reproduction (tools/reproduce_paper) is a research tool: its tests follow
# TCLF_BUILD_RESEARCH_TOOLS through tclf_folder_skipped, like the bench's below.
tclf_folder_skipped(paper_skipped tools/reproduce_paper)
if(NOT paper_skipped)
  # The paper's Sec. 6.4 claims, checked on the in-process reproduction of Sec. 6.3.
  tclf_add_gtest(test_paper_claims.cpp LINKLIBS tclf::paper_sim LABELS tools)
endif()

# End to end: the program writes metrics.json and the CSVs, and the plot script turns them into
# the two figures (native builds with Debian's python3 + numpy + matplotlib only).
if(NOT paper_skipped AND NOT CMAKE_CROSSCOMPILING AND EXISTS /usr/bin/python3)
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
# and write what they promise (the benchmarks themselves are not tests). tools/bench and
# tools/estimate_region are host-only: the aarch64 preset leaves them out through
# TCLF_SKIP_SUBDIRECTORIES, and their tests with them; tools/bench is left out too when
# TCLF_BUILD_RESEARCH_TOOLS is off.
tclf_folder_skipped(bench_skipped tools/bench)
tclf_folder_skipped(region_skipped tools/estimate_region)
tclf_folder_skipped(loop_latency_skipped tools/bench/loop_latency)
tclf_folder_skipped(sil_speed_skipped tools/bench/sil_speed)
tclf_folder_skipped(envelope_check_skipped tools/bench/envelope_check)
if(NOT bench_skipped)
  tclf_add_gtest(test_bench_smoke.cpp LINKLIBS tclf_bench_scenarios tclf_nmpc LABELS tools
                 DEFINITIONS TCLF_BENCH_COMPARE_EXE="$<TARGET_FILE:tclf-bench-compare>"
                 DEPENDS tclf-bench-compare)
endif()
if(NOT region_skipped AND NOT bench_skipped)  # test_region links tclf_bench_scenarios
  tclf_add_gtest(test_region.cpp LINKLIBS tclf_region tclf_bench_scenarios LABELS tools
                 DEFINITIONS TCLF_ESTIMATE_REGION_EXE="$<TARGET_FILE:tclf-estimate-region>"
                 DEPENDS tclf-estimate-region)
endif()

# --- loop latency and SIL speed: smoke tests that the programs run briefly and write their JSON
# (tools/bench/loop_latency, tools/bench/sil_speed); no timing is asserted ---
if(NOT loop_latency_skipped)
  set(loop_latency_dds)
  if(TCLF_WITH_DDS)
    set(loop_latency_dds TCLF_LOOP_LATENCY_DDS=1)  # the program has --dds-traffic
  endif()
  tclf_add_gtest(test_loop_latency_smoke.cpp LABELS tools TIMEOUT 120
                 DEFINITIONS TCLF_LOOP_LATENCY_EXE="$<TARGET_FILE:tclf-loop-latency>"
                             TCLF_SMOKE_OUT_DIR="${CMAKE_CURRENT_BINARY_DIR}" ${loop_latency_dds}
                 DEPENDS tclf-loop-latency)
endif()
if(NOT sil_speed_skipped)
  tclf_add_gtest(test_sil_speed_smoke.cpp LABELS tools TIMEOUT 300
                 DEFINITIONS TCLF_SIL_SPEED_EXE="$<TARGET_FILE:tclf-sil-speed>"
                             TCLF_SMOKE_OUT_DIR="${CMAKE_CURRENT_BINARY_DIR}"
                 DEPENDS tclf-sil-speed)
endif()

# The closed-loop envelope check on 20 references: its JSON's fields, zero violations, the same
# JSON for one thread and two (tools/bench/envelope_check); no timing is asserted. A binary of its
# own: it needs the program only, not the other tools' tests and their libraries.
if(NOT envelope_check_skipped)
  tclf_add_gtest(test_envelope_check_smoke.cpp OWN_EXECUTABLE LABELS tools TIMEOUT 300
                 DEFINITIONS TCLF_ENVELOPE_CHECK_EXE="$<TARGET_FILE:tclf-envelope-check>"
                             TCLF_SMOKE_OUT_DIR="${CMAKE_CURRENT_BINARY_DIR}"
                 DEPENDS tclf-envelope-check)
endif()

# tools/with-vcan's choice of a way to a vcan0 (host, uml, uml-shim, qemu), with fake guests, on
# any CPU; and the vcan stage's refusal of skipped vcan tests (host shell scripts: native only).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME test_with_vcan COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/test_with_vcan.sh
                                       ${PROJECT_BINARY_DIR})
  set_tests_properties(test_with_vcan PROPERTIES LABELS tools TIMEOUT 120 FAIL_REGULAR_EXPRESSION "FAIL - ")
  # tools/lib/deps.sh on a fake fresh machine: multiarch added before apt-get reads the lists.
  add_test(NAME test_deps COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/test_deps.sh)
  set_tests_properties(test_deps PROPERTIES LABELS tools TIMEOUT 60 FAIL_REGULAR_EXPRESSION "FAIL - ")
endif()

# The candump decoders (tools/dbc: tclf_candump_decode.py, canopen_candump_decode.py,
# odrive_candump_decode.py with the DBCs generated by odrive_cansimple_dbc.py) on golden frames
# computed by hand from CiA 301/402 and ODrive's CANSimple sources, and dbc_cross_decode: 1,000
# random frames per DBC decoded by two third-party DBC libraries against them, Debian's
# python3-canmatrix and cantools (vendored in tests/third_party/python, reached through
# PYTHONPATH; without it the test fails). stdlib Python + Debian packages, native builds.
if(NOT CMAKE_CROSSCOMPILING AND EXISTS /usr/bin/python3)
  foreach(decoder tclf canopen odrive dbc_cross)
    add_test(NAME ${decoder}_decode
             COMMAND /usr/bin/python3 -m unittest discover -s ${CMAKE_CURRENT_SOURCE_DIR}
                     -p test_${decoder}_decode.py)
    set_tests_properties(${decoder}_decode PROPERTIES LABELS tools TIMEOUT 60)
  endforeach()
  set_tests_properties(dbc_cross_decode PROPERTIES ENVIRONMENT
                       "PYTHONPATH=${PROJECT_SOURCE_DIR}/tests/third_party/python")
  # tclf-cia402-doc --dcf against the config-table test's golden SDO frames.
  add_test(NAME cia402_dcf
           COMMAND /usr/bin/python3 -m unittest discover -s ${CMAKE_CURRENT_SOURCE_DIR}
                   -p test_cia402_dcf.py)
  set_tests_properties(cia402_dcf PROPERTIES LABELS tools TIMEOUT 60 ENVIRONMENT
                       "TCLF_CIA402_DOC=$<TARGET_FILE:tclf_cia402_doc_tool>;TCLF_DOC_CIA402=${TCLF_DOC_CIA402}")
endif()
