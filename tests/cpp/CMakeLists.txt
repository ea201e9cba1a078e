# C++ unit tests: one executable per area, each registered with ctest.
add_library(tc_test_support STATIC test_harness.cpp random_model.cpp small_frank.cpp small_adam.cpp)
target_include_directories(tc_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tc_test_support PUBLIC tc_core PRIVATE tc_compile_options)

# Every tests/cpp/test_*.cpp is one test executable.
file(GLOB TC_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
list(FILTER TC_TEST_SOURCES EXCLUDE REGEX "test_harness\\.cpp$")
foreach(source IN LISTS TC_TEST_SOURCES)
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE tc_test_support tc_compile_options)
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  # The harness exits 77 when every test of the executable was skipped.
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()
target_link_libraries(test_model_file PRIVATE nlohmann_json::nlohmann_json)
