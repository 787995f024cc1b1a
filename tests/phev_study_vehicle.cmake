# phev_study with --vehicle data/vehicles/reference-parallel-hev.json writes byte-identical
# trajectories to the built-in default (issue 14), and the series hybrid runs from its file.
# Reduced grids for the parallel runs keep it to about a second.
set(grids --soc-points 31 --temp-points 21 --control-points 11)
file(REMOVE_RECURSE ${OUT}-builtin ${OUT}-file ${OUT}-series)
execute_process(COMMAND ${EXE} ${grids} --out ${OUT}-builtin --no-plots --quiet
                RESULT_VARIABLE rc1 ERROR_VARIABLE e1)
execute_process(COMMAND ${EXE} --vehicle ${DATA}/vehicles/reference-parallel-hev.json ${grids}
                        --out ${OUT}-file --no-plots --quiet
                RESULT_VARIABLE rc2 ERROR_VARIABLE e2)
if(NOT rc1 EQUAL 0 OR NOT rc2 EQUAL 0)
  message(FATAL_ERROR "phev_study failed: built-in ${rc1} ${e1}; vehicle file ${rc2} ${e2}")
endif()
foreach(f study_A.csv study_B.csv study_C.csv study_C-coupled.csv)
  file(READ ${OUT}-builtin/${f} a)
  file(READ ${OUT}-file/${f} b)
  string(LENGTH "${a}" n)
  if(n LESS 1000 OR NOT a STREQUAL b)
    message(FATAL_ERROR "${f} differs between the built-in vehicle and the reference file")
  endif()
endforeach()
# the series hybrid from its file: studies A, B, C optimal on JN-1015
# (the file's own grids: coarser ones cannot hold the temperature target)
execute_process(COMMAND ${EXE} --vehicle ${DATA}/vehicles/series-hybrid.json --out ${OUT}-series --no-plots --json
                RESULT_VARIABLE rc3 OUTPUT_VARIABLE js ERROR_VARIABLE e3)
if(NOT rc3 EQUAL 0)
  message(FATAL_ERROR "series hybrid failed (${rc3}): ${e3}")
endif()
string(JSON arch GET "${js}" vehicle architecture)
string(JSON n LENGTH "${js}" studies)
if(NOT arch STREQUAL "series" OR NOT n EQUAL 3)
  message(FATAL_ERROR "series run: architecture ${arch}, ${n} studies")
endif()
foreach(f study_A.csv study_B.csv study_C.csv)
  if(NOT EXISTS ${OUT}-series/${f})
    message(FATAL_ERROR "series run did not write ${f}")
  endif()
endforeach()
file(READ ${OUT}-series/study_A.csv head LIMIT 400)
if(NOT head MATCHES "generator_power_W")
  message(FATAL_ERROR "series study_A.csv has no generator_power_W column")
endif()
