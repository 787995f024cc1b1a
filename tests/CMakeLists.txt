find_package(Catch2 2.13 REQUIRED)
include(Catch)

option(DPEMS_PACKAGE_TESTS "Test find_package and add_subdirectory consumers" ON)

# One executable per area keeps rebuilds short; ctest sees every TEST_CASE.
set(DPEMS_TESTS
  test_grid
  test_known_answers
  test_two_tanks
  test_invariants
  test_errors
  test_hev_components
  test_hev_studies
  test_properties
  test_final_state
  test_kernels
  test_pipeline
  test_pipeline_targets
  test_resources
  test_vehicle_files
  test_hev_docs
  test_simd
)
foreach(t IN LISTS DPEMS_TESTS)
  # catch_discover_tests cuts a test name at ';' (CMake's list separator): that ctest entry
  # then matches no test case and passes without running anything. Refuse such names here.
  file(READ ${t}.cpp src)
  string(REGEX MATCH "TEST_CASE[A-Z_]*\\([ \n]*\"[^\"]*;[^\"]*\"" bad "${src}")
  if(bad)
    message(FATAL_ERROR "tests/${t}.cpp: a test name with ';' (${bad}): ctest would never run "
                        "it; use ',' instead")
  endif()
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE dpems_dev Catch2::Catch2WithMain)
  target_compile_definitions(${t} PRIVATE DPEMS_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  # the study program's headers (phev_study/studies.hpp, ...) are not part of the library
  target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR}/examples)
  catch_discover_tests(${t} TEST_PREFIX "${t}: " PROPERTIES TIMEOUT 900)
endforeach()
# dpems::simd's batch equals the scalar code lane by lane exactly when neither is contracted into
# fused multiply-adds (GCC contracts by default in GNU mode, inside AVX2/AVX-512 functions too)
target_compile_options(test_simd PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
# The same for "the split HEV model equals its monolithic evaluation": both forms run the same
# formulas, bit for bit only where the compiler may not fuse them differently in each (GCC
# contracts by inlining context: with -march=native the forms differed by 1 ulp in 286 of 20 k
# cost-to-go values once a change elsewhere moved the inlining)
target_compile_options(test_hev_studies PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
# MATLAB files: only the tests that read or write them link libmatio
target_link_libraries(test_vehicle_files PRIVATE dpems_matio)

# Every public header compiles on its own (and twice in one TU: include guards). A compile-only
# check: the sanitizer stages of CI turn it off (it would add one instrumented TU per header).
option(DPEMS_HEADER_TESTS "Compile every public header on its own" ON)
if(DPEMS_HEADER_TESTS)
  file(GLOB_RECURSE DPEMS_PUBLIC_HEADERS RELATIVE ${PROJECT_SOURCE_DIR}/include
       ${PROJECT_SOURCE_DIR}/include/dpems/*.hpp)
  set(header_sources "")
  foreach(h IN LISTS DPEMS_PUBLIC_HEADERS)
    string(MAKE_C_IDENTIFIER "${h}" id)
    set(src ${CMAKE_CURRENT_BINARY_DIR}/headers/${id}.cpp)
    file(WRITE ${src}.in "#include <${h}>\n#include <${h}>\n")
    configure_file(${src}.in ${src} COPYONLY)
    list(APPEND header_sources ${src})
  endforeach()
  add_library(test_headers OBJECT ${header_sources})
  target_link_libraries(test_headers PRIVATE dpems_dev dpems_matio)
endif()

# Models that break the concept must not compile, with a message naming the requirement.
function(dpems_compile_fail name regex)
  add_executable(cf_${name} EXCLUDE_FROM_ALL compile_fail/${name}.cpp)
  target_link_libraries(cf_${name} PRIVATE dpems::dpems)
  add_test(NAME "compile_fail: ${name}"
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target cf_${name})
  set_tests_properties("compile_fail: ${name}" PROPERTIES PASS_REGULAR_EXPRESSION "${regex}"
                       RUN_SERIAL TRUE)
endfunction()
dpems_compile_fail(missing_state_dim "the model needs `static constexpr std::size_t state_dim`")
dpems_compile_fail(wrong_step_signature "the model needs `StepResult<state_dim> step")
dpems_compile_fail(missing_exogenous "the model needs a copyable type `Exogenous`")
dpems_compile_fail(non_const_step "the model needs `StepResult<state_dim> step")
dpems_compile_fail(non_const_prepare "the model needs `Prepared prepare\\(const")
dpems_compile_fail(prepared_not_default_constructible
                   "`Prepared` must be default-constructible and copyable")
dpems_compile_fail(step_point_swapped "the model needs `StepResult<state_dim> step_point\\(const")
dpems_compile_fail(split_without_prepared "but no type `Prepared`")
# The control case: the same mechanism builds a correct model.
add_executable(cf_good_model EXCLUDE_FROM_ALL compile_fail/good_model.cpp)
target_link_libraries(cf_good_model PRIVATE dpems::dpems)
add_test(NAME "compile_fail: good model compiles"
         COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target cf_good_model)
set_tests_properties("compile_fail: good model compiles" PROPERTIES RUN_SERIAL TRUE)
add_executable(cf_plain_model_opt_out EXCLUDE_FROM_ALL compile_fail/plain_model_opt_out.cpp)
target_link_libraries(cf_plain_model_opt_out PRIVATE dpems::dpems)
add_test(NAME "compile_fail: a plain model opting out of the split checks compiles"
         COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target cf_plain_model_opt_out)
set_tests_properties("compile_fail: a plain model opting out of the split checks compiles"
                     PROPERTIES RUN_SERIAL TRUE)

if(DPEMS_PACKAGE_TESTS)
  foreach(mode install subdirectory)
    add_test(NAME "package: ${mode}"
             COMMAND ${CMAKE_COMMAND} -DMODE=${mode} -DSOURCE=${PROJECT_SOURCE_DIR}
                     -DWORK=${CMAKE_CURRENT_BINARY_DIR}/package-${mode}
                     -DCXX=${CMAKE_CXX_COMPILER}
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/package/run.cmake)
    set_tests_properties("package: ${mode}" PROPERTIES TIMEOUT 600)
  endforeach()
endif()

# The study program end to end at reduced grids, and its error handling.
if(TARGET phev_study)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/phev_study_out)
  add_test(NAME "phev_study: reduced run writes results"
           COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:phev_study> -DOUT=${out}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/phev_study_run.cmake)
  # DPM's own settings (61 SOC points, 21 controls, penalty with MyInf 1000, policy forward)
  # end optimal: the forward pass accepts what the backward pass reached (exit 0)
  add_test(NAME "phev_study: study A with DPM's settings ends optimal"
           COMMAND phev_study --study A --soc-points 61 --control-points 21
                   --final-state penalty --infeasible-cost 1000 --forward policy --no-plots
                   --quiet --out ${out}-dpm)
  # a point target (the README's kind) with the default method
  add_test(NAME "phev_study: a point SOC target is reached"
           COMMAND phev_study --study A --soc-final 0.555,0.555 --no-plots --quiet
                   --out ${out}-point)
  add_test(NAME "phev_study: a vehicle file reproduces the built-in vehicle byte for byte"
           COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:phev_study> -DOUT=${out}-vehicle
                   -DDATA=${PROJECT_SOURCE_DIR}/data
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/phev_study_vehicle.cmake)
  add_test(NAME "phev_study: a typo in a vehicle file is an error with its JSON path"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/typo-vehicle.json
                   --out ${out}-typo)
  set_tests_properties("phev_study: a typo in a vehicle file is an error with its JSON path"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "typo-vehicle.json: /battery/capacity_ah: expected a known key")
  add_test(NAME "phev_study: a bad option is rejected with a hint"
           COMMAND phev_study --soc-points two)
  set_tests_properties("phev_study: a bad option is rejected with a hint" PROPERTIES
    PASS_REGULAR_EXPRESSION "--soc-points: expected a whole number >= 2, got 'two'")
  add_test(NAME "phev_study: a bad --stage-speeds is rejected with the choices"
           COMMAND phev_study --stage-speeds middle)
  set_tests_properties("phev_study: a bad --stage-speeds is rejected with the choices" PROPERTIES
    PASS_REGULAR_EXPRESSION "--stage-speeds: expected mean, start or end, got 'middle'")
  # a trace in km/h read as m/s (432 km/h): warned about before the solve, whatever follows
  add_test(NAME "phev_study: a cycle in km/h is warned about"
           COMMAND phev_study --study A --soc-points 21 --no-plots --quiet
                   --cycle ${CMAKE_CURRENT_SOURCE_DIR}/data/kmh-trace.csv --out ${out}-kmh)
  set_tests_properties("phev_study: a cycle in km/h is warned about" PROPERTIES
    PASS_REGULAR_EXPRESSION "the cycle's top speed is 120 m/s \\(432 km/h, stage 53\\)")
  # an urban trace in km/h tops at 50 "m/s" (180 km/h): its 3.75 m/s^2 accelerations tell it
  add_test(NAME "phev_study: an urban cycle in km/h is warned about"
           COMMAND phev_study --study A --soc-points 21 --no-plots --quiet
                   --cycle ${CMAKE_CURRENT_SOURCE_DIR}/data/kmh-urban-trace.csv
                   --out ${out}-kmh-urban)
  set_tests_properties("phev_study: an urban cycle in km/h is warned about" PROPERTIES
    PASS_REGULAR_EXPRESSION
    "the cycle's top speed is 50 m/s \\(180 km/h, stage [0-9]+\\), with accelerations up to 3.[0-9]+ m/s\\^2.*or the cycle's speed unit: 3.75 m/s\\^2 is steeper than most test cycles'")
  # a motor torque limit cut short of its map: extended from its last segment, warned about
  add_test(NAME "phev_study: a motor torque limit short of its map is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/short-motor-limit.json
                   --study A --soc-points 21 --no-plots --quiet --out ${out}-short-limit)
  set_tests_properties("phev_study: a motor torque limit short of its map is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: the motor's torque limit ends at 300 rad/s, below its efficiency map's highest speed, 600 rad/s")
  # a transposed map whose axes look alike both ways round (the transposition check cannot
  # tell): warned about (a re-trial's ran optimal at +20 % fuel without a word)
  add_test(NAME "phev_study: a motor map short of its torque limit's speeds is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/transposed-series.json
                   --study A --soc-points 21 --no-plots --quiet --out ${out}-transposed)
  set_tests_properties("phev_study: a motor map short of its torque limit's speeds is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: the traction motor's efficiency map covers speeds up to 400 rad/s and torques up to 600 N m, its torque limit speeds up to 600 rad/s.*if the map is transposed")
  # a thermal mass 100x too small: study B's pack heats to 700 degC (a re-trial's was optimal
  # without a word)
  add_test(NAME "phev_study: a pack that heats beyond any cell's limit is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/light-pack.json
                   --study B --soc-points 21 --no-plots --quiet --out ${out}-light-pack)
  set_tests_properties("phev_study: a pack that heats beyond any cell's limit is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: study B: the pack's temperature peaks at [0-9.]+ degC, above what lithium-ion cells survive")
  # one row of the engine's full-load curve ten times its neighbours (194 N m written 1940): a
  # trial's typo passed every check at -1.0 % fuel
  add_test(NAME "phev_study: a typo in a full-load curve is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/engine-typo.json
                   --study A --soc-points 31 --control-points 5 --no-plots --quiet
                   --out ${out}-engine-typo)
  set_tests_properties("phev_study: a typo in a full-load curve is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: the engine's full-load torque is 1940 N m at 280 rad/s, over 3 times its neighbours' \\(190 N m at 224 rad/s, 197 N m at 336 rad/s\\)")
  # one engine efficiency a tenth of its neighbours' (0.446 written 0.0446): a trial's 0.04 for
  # 0.40 ran optimal at +5 % fuel without a word
  add_test(NAME "phev_study: a typo in the engine's efficiency is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/engine-eta-typo.json
                   --study A --soc-points 31 --control-points 5 --no-plots --quiet
                   --out ${out}-engine-eta-typo)
  set_tests_properties("phev_study: a typo in the engine's efficiency is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: the engine's efficiency eta_internal is 0.0446 at 336 rad/s, under a third of its neighbours' \\(0.445 at 280 rad/s, 0.445 at 392 rad/s\\)")
  # a valid vehicle the boundary line's search cannot follow: --final-state auto solves study A
  # with the level set and says so (a trial's stopped with the boundary line's error, exit 2)
  add_test(NAME "phev_study: auto falls back to the level set where the boundary line fails"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/boundary-fallback/city-car.json
                   --study A --soc-points 41 --control-points 21 --no-plots --quiet
                   --out ${out}-boundary-fallback)
  set_tests_properties("phev_study: auto falls back to the level set where the boundary line fails"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: study A: solved with the level set: --final-state auto's boundary line cannot follow this vehicle \\(boundary line, stage [0-9]+: expected each control's arcs")
  # JN-1015 as a QSS-style stage table: stage k holds the speed at its start and the forward
  # difference (v_{k+1} - v_k) / 1 s, at 4 decimals, made from data/cycles/jn1015.csv with the
  # reference gears of the stage it ends in. A trial's such table ran as mean speeds at -7 %
  # fuel without a word; --stage-speeds start reads it as meant.
  add_test(NAME "phev_study: a stage table of start speeds is warned about"
           COMMAND phev_study --cycle ${CMAKE_CURRENT_SOURCE_DIR}/data/jn1015-start-speeds.csv
                   --study A --soc-points 31 --control-points 5 --no-plots --quiet
                   --out ${out}-start-speeds)
  set_tests_properties("phev_study: a stage table of start speeds is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: [^ ]*jn1015-start-speeds.csv: its speeds fit start-of-stage speeds with forward-difference accelerations \\(QSS style\\).*read it with phev_study --stage-speeds start")
  add_test(NAME "phev_study: --stage-speeds start reads a table of start speeds without a warning"
           COMMAND phev_study --cycle ${CMAKE_CURRENT_SOURCE_DIR}/data/jn1015-start-speeds.csv
                   --stage-speeds start --study A --soc-points 31 --control-points 5 --no-plots
                   --quiet --out ${out}-start-speeds-read)
  set_tests_properties("phev_study: --stage-speeds start reads a table of start speeds without a warning"
    PROPERTIES FAIL_REGULAR_EXPRESSION "warning|error")
  # a motor map that stops at 80 N m under a 130 N m limit: the motor gives 80 N m at most (a
  # trial's map to 100 N m under 250 ran optimal at +2.2 % fuel without a word)
  add_test(NAME "phev_study: a motor map short of its torque limit's torques is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/short-torque-motor-map.json
                   --study A --soc-points 31 --control-points 5 --no-plots --quiet
                   --out ${out}-short-torque-map)
  set_tests_properties("phev_study: a motor map short of its torque limit's torques is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: the motor's efficiency map covers torques up to 80 N m, its torque limit reaches 130 N m: the motor gives at most 80 N m")
  # a temperature-dependent cell table from 25 degC under the 10-30 degC grid: clamped there (a
  # trial's table from 25 under a start at 15: -0.7 % fuel without a word)
  add_test(NAME "phev_study: a cell table short of the study's temperatures is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/cell-table-from-25C.json
                   --study C --battery temp-dependent --soc-points 21 --temp-points 11 --control-points 5
                   --no-plots --quiet --out ${out}-cell-table-from-25C)
  set_tests_properties("phev_study: a cell table short of the study's temperatures is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: the temperature-dependent pack's cell table covers 25 to 41 degC, the study's temperatures \\(grid and start\\) 10 to 30 degC")
  # 11 SOC points widen the target [0.55, 0.56] to [0.54, 0.57]: the path ends at 0.54, below
  # the target as given, with less fuel than a charge-sustaining one; the run says so
  add_test(NAME "phev_study: a final SOC outside the target is warned about"
           COMMAND phev_study --study A --soc-points 11 --no-plots --quiet --out ${out}-widened)
  set_tests_properties("phev_study: a final SOC outside the target is warned about" PROPERTIES
    PASS_REGULAR_EXPRESSION
    "study A: its final SOC 0.54 lies outside the target \\[0.55, 0.56\\] \\(the grid widened it to one cell")
  # a 50 Hz logger's trace with its times in ms: 20 "s" steps, hardly any acceleration
  add_test(NAME "phev_study: a fast trace in milliseconds is warned about"
           COMMAND phev_study --study A --soc-points 21 --no-plots --quiet
                   --cycle ${CMAKE_CURRENT_SOURCE_DIR}/data/ms-50hz-trace.csv --out ${out}-ms)
  set_tests_properties("phev_study: a fast trace in milliseconds is warned about" PROPERTIES
    PASS_REGULAR_EXPRESSION
    "warning: the cycle's time step is 20 s, over 1001 stages .* logged at 50 Hz with its times in milliseconds")
  # an engine map that starts far above idle: extrapolated down to idle, warned about
  add_test(NAME "phev_study: an engine map far above idle is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/idle-below-map.json
                   --study A --no-plots --quiet --out ${out}-idle)
  set_tests_properties("phev_study: an engine map far above idle is warned about" PROPERTIES
    PASS_REGULAR_EXPRESSION
    "warning: the engine map starts at 112 rad/s, above the idle speed 60 rad/s.*add map rows down to the idle speed")
  # a target one cell of the SOC grid wide: study C ends optimal, 5 % from the cost-to-go its
  # grid gave the start, and the run says so with the grid that widens the target
  add_test(NAME "phev_study: a fuel far from the grid's estimate is warned about"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/coarse-soc-grid.json
                   --study C --no-plots --quiet --out ${out}-coarse)
  set_tests_properties("phev_study: a fuel far from the grid's estimate is warned about"
    PROPERTIES PASS_REGULAR_EXPRESSION
    "warning: study C: its fuel \\([0-9.]+ kg\\) differs by [0-9.]+ % from the cost-to-go its grid gave the start.*refine the grid: --soc-points 151")
  # an option twice with different values: which one was meant is unknown
  add_test(NAME "phev_study: an option given twice is refused"
           COMMAND phev_study --soc-points 21 --study A --soc-points 31 --out ${out}-twice)
  set_tests_properties("phev_study: an option given twice is refused" PROPERTIES
    PASS_REGULAR_EXPRESSION
    "--soc-points: expected the option once, got it 2 times with different values \\('21', '31'\\)")
  # a van of a trial's own (data/van: 5 gears, its own maps): without --cycle it runs JN-1015
  # in the gears of its shift rule, not the reference 6-speed's gears of jn1015_with_gears.csv
  add_test(NAME "phev_study: another gearbox runs the default cycle in its own gears"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/van/van.json --study A
                   --soc-points 41 --control-points 11 --no-plots --out ${out}-van)
  set_tests_properties("phev_study: another gearbox runs the default cycle in its own gears"
    PROPERTIES FAIL_REGULAR_EXPRESSION "ended with status|: expected "
    PASS_REGULAR_EXPRESSION
    "note: no --cycle: JN-1015 \\(.*/cycles/jn1015.csv\\) in the gears of the vehicle's shift rule.*jn1015.csv")
  # ... and told when a cycle's own gear column overrides its shift rule
  add_test(NAME "phev_study: another gearbox on a cycle with gears is told"
           COMMAND phev_study --vehicle ${CMAKE_CURRENT_SOURCE_DIR}/data/van/van.json --study A
                   --cycle ${PROJECT_SOURCE_DIR}/data/cycles/jn1015_with_gears.csv
                   --soc-points 41 --control-points 11 --no-plots --out ${out}-van-gears)
  set_tests_properties("phev_study: another gearbox on a cycle with gears is told"
    PROPERTIES FAIL_REGULAR_EXPRESSION "ended with status|: expected "
    PASS_REGULAR_EXPRESSION
    "note: .*jn1015_with_gears.csv prescribes its gears \\(its gear column\\): the vehicle's shift rule is not used")
  add_test(NAME "phev_study: a missing cycle file is reported"
           COMMAND phev_study --cycle /nonexistent.csv --out ${out}-missing)
  set_tests_properties("phev_study: a missing cycle file is reported" PROPERTIES
    PASS_REGULAR_EXPRESSION "/nonexistent.csv: expected a readable file")
endif()

add_test(NAME "readme: quick start is examples/quick_start.cpp"
         COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/readme_quick_start.cmake)
add_test(NAME "tutorial: docs/tutorial-own-model.md is examples/tutorial_own_model.cpp"
         COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -DDOC=docs/tutorial-own-model.md
                 -DCODE=examples/tutorial_own_model.cpp -P ${CMAKE_CURRENT_SOURCE_DIR}/doc_code.cmake)
if(TARGET tutorial_own_model)
  add_test(NAME "examples: tutorial, four model forms" COMMAND tutorial_own_model)
  set_tests_properties("examples: tutorial, four model forms" PROPERTIES
    PASS_REGULAR_EXPRESSION "point_split +optimal.*split, vector step +optimal.*same optimum in all four forms: yes")
endif()
if(TARGET quick_start)
  add_test(NAME "examples: quick start" COMMAND quick_start)
  set_tests_properties("examples: quick start" PROPERTIES
    PASS_REGULAR_EXPRESSION "optimal, cost 0.2500, u = 0.25 0.25 0.25 0.25")
  add_test(NAME "examples: one state (fishery)" COMMAND example_one_state)
  add_test(NAME "examples: two states (two tanks)" COMMAND example_two_state)
endif()

# Fault injection (issue 13): shell metacharacters, files it did not create, gnuplot failing, a
# full disk (a tmpfs, as root), endless inputs, signals in every phase, two concurrent runs, a
# process limit, a broken manifest, validation before the first solve. Exit 77 = skipped.
if(TARGET phev_study)
  foreach(case shell user-files gnuplot-fails disk-full endless-inputs signals concurrent
          process-limit manifest validate-first hostile)
    add_test(NAME "phev_study faults: ${case}"
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/phev_study_faults.sh ${case}
                     $<TARGET_FILE:phev_study> ${PROJECT_SOURCE_DIR}/data
                     ${CMAKE_CURRENT_BINARY_DIR}/phev_study_faults)
    set_tests_properties("phev_study faults: ${case}" PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
  endforeach()
  # the concurrent case times the refusal of the second run: not beside other heavy tests
  set_tests_properties("phev_study faults: concurrent" PROPERTIES RUN_SERIAL TRUE)
endif()

# Ctrl-C during a long solve stops cleanly with a message, a non-zero exit and no output files.
if(TARGET phev_study)
  add_test(NAME "phev_study: Ctrl-C stops a long solve cleanly"
           COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:phev_study>
                   -DOUT=${CMAKE_CURRENT_BINARY_DIR}/phev_study_interrupt
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/phev_study_interrupt.cmake)
endif()

# Sizing sweeps (issue 15): `phev_study sweep` on data/sweeps/capacity-x-final-drive.json, whole
# and as 3 shards under GNU parallel, rerun, resume after SIGINT/SIGTERM/SIGKILL, bad input,
# users' files. Label "sweep": scripts/run-tests.sh runs them in the gcc stage only.
if(TARGET phev_study)
  foreach(case shards rerun resume bad-input warnings user-files)
    add_test(NAME "phev_study sweep: ${case}"
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/phev_study_sweep.sh ${case}
                     $<TARGET_FILE:phev_study> ${PROJECT_SOURCE_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/phev_study_sweep)
    set_tests_properties("phev_study sweep: ${case}" PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300
                         LABELS sweep)
  endforeach()
endif()
# A single-node Slurm cluster (started by the script as root; it installs slurm-wlm and munge
# when missing) runs the example as a job array of 3 tasks and a merge job. Skipped (77) when
# not root or when the daemons do not come up.
if(TARGET phev_study)
  add_test(NAME "phev_study sweep: slurm job array"
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sweep_slurm.sh $<TARGET_FILE:phev_study>
                   ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/phev_study_sweep)
  set_tests_properties("phev_study sweep: slurm job array" PROPERTIES SKIP_RETURN_CODE 77
                       TIMEOUT 600 LABELS sweep RUN_SERIAL TRUE)
endif()
