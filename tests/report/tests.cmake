# tests/report/: the report stage (included from tests/CMakeLists.txt).
pkg_check_modules(KB_XML2 REQUIRED IMPORTED_TARGET libxml-2.0)

# units: ticks, templates, statistics, parameters, inputs, plot pixels and SVG, marks
kb_add_test(test_report SOURCES report/test_report.c report/report_fixture.c
            LIBS kb_report kb_cv kb_verify PkgConfig::KB_XML2)

# the study report of a sweep: trend logic on hand-made tables, summary.csv,
# a whole study report from fixture runs
kb_add_test(test_report_study SOURCES report/test_report_study.c report/report_fixture.c
            LIBS kb_report kb_cv TIMEOUT 120)

# whole reports: HTML well-formed and self-contained, PDF pages/text/fonts,
# synthetic and incomplete runs, reproducible bytes, atomic failure
kb_add_test(test_report_output SOURCES report/test_report_output.c report/report_fixture.c
            LIBS kb_report kb_cv PkgConfig::KB_XML2 TIMEOUT 300)

# the site the browser checks load (a synthetic job with three videos)
set(KB_REPORT_SITE ${CMAKE_BINARY_DIR}/tests/report/site)
add_test(NAME test_report_site COMMAND test_report_output --site ${KB_REPORT_SITE})
set_tests_properties(test_report_site PROPERTIES FIXTURES_SETUP report_site TIMEOUT 120)

# headless Chromium (skipped with return code 77 when chromium is not installed)
add_test(NAME test_report_chromium_load
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report/chromium_check.sh ${KB_REPORT_SITE}/job/report.html load)
set_tests_properties(test_report_chromium_load PROPERTIES
  FIXTURES_REQUIRED report_site SKIP_RETURN_CODE 77 TIMEOUT 240 RUN_SERIAL TRUE)
foreach(video 0 1 2)
  add_test(NAME test_report_chromium_video_${video}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report/chromium_check.sh ${KB_REPORT_SITE}/job/report.html video ${video})
  set_tests_properties(test_report_chromium_video_${video} PROPERTIES
    FIXTURES_REQUIRED report_site SKIP_RETURN_CODE 77 TIMEOUT 240 RUN_SERIAL TRUE)
endforeach()

# `kneebench report` end to end
add_test(NAME test_report_cli
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report/test_report_cli.sh $<TARGET_FILE:kneebench>
                 ${KB_REPORT_SITE}/job ${CMAKE_BINARY_DIR}/tests/report/cli-out)
set_tests_properties(test_report_cli PROPERTIES FIXTURES_REQUIRED report_site TIMEOUT 120)

# the validation statistics of measured runs on hand-made rows with known answers
kb_add_test(test_report_validation SOURCES report/test_report_validation.c LIBS kb_report)
