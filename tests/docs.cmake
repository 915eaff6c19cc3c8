# The documentation's tests (tests/docs_check.py, Debian's /usr/bin/python3, no network):
#   docs_links_test    every relative link and image in README.md and docs/*.md resolves, anchors too
#   docs_options_test  every command and option of the CLI's --help is named in docs/, and the
#                      documentation names no option the CLI does not have
if(EXISTS /usr/bin/python3)
  set(VOLSKIN_DOCS_PYTHON /usr/bin/python3)
else()
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  set(VOLSKIN_DOCS_PYTHON ${Python3_EXECUTABLE})
endif()
add_test(NAME docs_links_test COMMAND ${VOLSKIN_DOCS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tests/docs_check.py links
  --source ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME docs_options_test COMMAND ${VOLSKIN_DOCS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tests/docs_check.py options
  --source ${CMAKE_CURRENT_SOURCE_DIR} --app $<TARGET_FILE:volskin>)
set_tests_properties(docs_links_test docs_options_test PROPERTIES TIMEOUT 120)

# function_length_test (tests/function_length.py, the same Python): no function body in src/ or
# apps/ over 80 lines, but those its allowlist names, each with its reason (the list only shrinks).
add_test(NAME function_length_test COMMAND ${VOLSKIN_DOCS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tests/function_length.py
  --source ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(function_length_test PROPERTIES TIMEOUT 60 LABELS unit)
