# CTest fixtures (CMakeLists.txt: sdf_horse_fixture, sdf_wolf_fixture, sdf_trex_fixture): the SDF segmentation of one shared asset,
# made once per ctest run for the entries that read it (test::sdf_segmentation, through
# VOLSKIN_SDF_FIXTURES). Writes OUTPUT/regions.om, OUTPUT/pieces.ply and OUTPUT/summary.json:
# `APP segment ASSET -o regions.om --method sdf --pieces pieces.ply --json`, ASSET below
# $VOLSKIN_DATA (else DATA_DEFAULT). Without the asset nothing is written (the tests then skip),
# and under VOLSKIN_REQUIRE_DATA=1 the fixture fails.
if(DEFINED ENV{VOLSKIN_DATA} AND NOT "$ENV{VOLSKIN_DATA}" STREQUAL "")
  set(data "$ENV{VOLSKIN_DATA}")
else()
  set(data "${DATA_DEFAULT}")
endif()
file(REMOVE_RECURSE "${OUTPUT}")
if(NOT EXISTS "${data}/${ASSET}")
  if("$ENV{VOLSKIN_REQUIRE_DATA}" STREQUAL "1")
    message(FATAL_ERROR "shared asset ${data}/${ASSET} not found (VOLSKIN_REQUIRE_DATA=1)")
  endif()
  message(STATUS "skipped: ${ASSET} not found")
  return()
endif()
file(MAKE_DIRECTORY "${OUTPUT}")
execute_process(COMMAND "${APP}" segment "${data}/${ASSET}" -o "${OUTPUT}/regions.om" --method sdf
  --pieces "${OUTPUT}/pieces.ply" --json OUTPUT_FILE "${OUTPUT}/summary.json" RESULT_VARIABLE status)
if(NOT status EQUAL 0)
  file(REMOVE_RECURSE "${OUTPUT}")
  message(FATAL_ERROR "volskin segment ${ASSET} --method sdf failed (${status})")
endif()
