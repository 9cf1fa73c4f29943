hil_add_test(recorder_test SOURCES recorder_test.cpp DEPS hil_record hil_dds hil_model LABELS deploy TIMEOUT 120)
add_dependencies(recorder_test hil-recorder)
# hil-recorder's logic without DDS: the bounded queue (drops counted, order kept), the reader thread's sync and
# stop (nothing queued at stop is lost), rows, the protocol's commands (deploy/recorder/recorder_core.hpp).
hil_add_test(recorder_core_test SOURCES recorder_core_test.cpp DEPS hil_recorder_core LABELS deploy TIMEOUT 60)
# The record's HDF5 writer alone: rows, padding, text, attributes, a writer killed between flushes.
hil_add_test(record_file_test SOURCES record_file_test.cpp DEPS hil_record LABELS deploy UNIT)
hil_add_test(launcher_test SOURCES launcher_test.cpp LABELS deploy TIMEOUT 600)
add_dependencies(launcher_test hil-recorder mpc plant_sim estimator hil_registry_json)
# The report's assertion logic (deploy/launcher/hil/report.py) as a library, no processes; Debian's python3
# (python3-numpy), as deploy/hil-launch uses.
add_test(NAME report_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/report_test.py)
set_tests_properties(report_test PROPERTIES LABELS "deploy" TIMEOUT 60)
# The launcher's guest-host agent (deploy/launcher/hil/guest_agent.py) and its file protocol, run on this host.
add_test(NAME guest_agent_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/guest_agent_test.py)
set_tests_properties(guest_agent_test PROPERTIES LABELS "deploy" TIMEOUT 60)
# The launcher's scenario logic for hosts ([host.*] kind, rt_priority) and dds_best_effort, without processes.
add_test(NAME scenario_hosts_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scenario_hosts_test.py)
set_tests_properties(scenario_hosts_test PROPERTIES LABELS "deploy" TIMEOUT 60)
# The launcher's modules one by one (deploy/launcher/hil/), without the testbench's processes: the registry's
# reader (on a fixture and on the build's registry.json), the scenario checks, the [host.*] network (fake ip),
# supervision, fault injection (fake ip, nft, tc, cansend) and one run with its command line (fake recorder);
# the scenario schema rule by rule, the fault acknowledgements and every scenario of the repository; hil-compare's
# response figures and report on a synthetic record (compare_test); hil-repeat's counts with a fake hil-launch
# (repeat_test); the runs' DDS domains, claimed by lock files (launcher_domains_test).
foreach(t launcher_registry_test launcher_scenario_test launcher_hosts_test launcher_supervise_test
          launcher_faults_test launcher_run_test launcher_schema_test compare_test repeat_test
          launcher_domains_test)
  add_test(NAME ${t} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/${t}.py)
  set_tests_properties(${t} PROPERTIES LABELS "deploy" TIMEOUT 120
                       ENVIRONMENT "HIL_REGISTRY=${CMAKE_BINARY_DIR}/share/hil/registry.json")
endforeach()
# Citations in code and docs point at doc pages, sections and repository files that exist, and at no path of a
# machine (docs/testing.md, "Doc citations"); with the scanner's own tests on a synthetic tree.
add_test(NAME doc_citations_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/doc_citations_test.py)
set_tests_properties(doc_citations_test PROPERTIES LABELS "deploy" TIMEOUT 60)
# hil-launch stopped by SIGTERM or SIGHUP mid-run stops everything it started (processes, the recorder; with
# --can a guest host, its tap and the launcher's namespaces) and still writes run.json and the report.
add_test(NAME launcher_signal_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/launcher_signal_test.py)
set_tests_properties(launcher_signal_test PROPERTIES LABELS "deploy" TIMEOUT 300
                     ENVIRONMENT "HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
add_test(NAME launcher_signal_can_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/launcher_signal_test.py --can)
set_tests_properties(launcher_signal_can_test PROPERTIES LABELS "deploy;vcan" TIMEOUT 300
                     ENVIRONMENT "HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
hil_vcan_test(launcher_signal_can_test)
# The CAN protocol's DBC file (actuator_gw/hil_cylinders.dbc: the generator's output, can_codec.hpp's identifiers,
# decoded by python3-canmatrix) and where the launcher's bus logs start (deploy/launcher/hil/buslog.py).
add_test(NAME dbc_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/dbc_test.py)
set_tests_properties(dbc_test PROPERTIES LABELS "deploy" TIMEOUT 60)
# The bus logger can_log (actuator_gw/can_log.cpp) on a real vcan beside candump -L: the same lines for known
# frames (data, remote, extended, DLC 0..8, error frames) and a burst, every frame counted, the kernel's drops
# reported (deploy/vcan-run: one guest boot, about 15 s).
add_test(NAME can_log_vcan_test
  COMMAND ${CMAKE_SOURCE_DIR}/deploy/vcan-run /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/can_log_vcan_test.py)
set_tests_properties(can_log_vcan_test PROPERTIES LABELS "deploy;vcan" TIMEOUT 120
                     ENVIRONMENT "HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin;VCAN_RUN_INTERFACES=vcan0")
hil_vcan_test(can_log_vcan_test)
# deploy/packages.txt is what the code uses: Python imports, CMake finds, the tools the scripts run (docs/testing.md).
add_test(NAME packages_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/packages_test.py)
set_tests_properties(packages_test PROPERTIES LABELS "deploy" TIMEOUT 60)
# The launcher's [host.*] network with real namespaces before any guest has booted: a DDS participant made in the
# launcher's namespace (as the recorder's is) announces the bridge's address, not 127.0.0.1 alone (the bridge
# keeps its carrier with taps only; docs/launcher.md, "Guest hosts and the bridge's carrier"); about 1 s.
add_test(NAME launcher_network_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/launcher_network_test.py)
set_tests_properties(launcher_network_test PROPERTIES LABELS "deploy;dds" TIMEOUT 60
                     ENVIRONMENT "HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
# Fast DDS discovery between two namespaces with multicast dropped, through a discovery server of fastdds-tools
# (`fastdds discovery`; docs/launcher.md, "Many hosts without multicast: a discovery server"); about 12 s.
add_test(NAME discovery_server_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/discovery_server_test.py)
set_tests_properties(discovery_server_test PROPERTIES LABELS "deploy;dds" TIMEOUT 120
                     ENVIRONMENT "HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
