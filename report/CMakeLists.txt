# report/: the validation report of a run or a job: plots drawn with cairo as
# vectors (SVG for report.html, vector paths in report.pdf), report.html filled
# from templates/, report.pdf with cairo. It reads state files, rendered media
# and templates; it links neither solver code nor the OpenCV shim.

pkg_check_modules(KB_CAIRO REQUIRED IMPORTED_TARGET cairo cairo-pdf cairo-svg cairo-ft fontconfig)
pkg_check_modules(KB_YAML REQUIRED IMPORTED_TARGET yaml-0.1)

# The templates are compiled in (so the program works from any directory);
# kb_report_desc.template_dir overrides them at run time.
set(KB_TEMPLATE_DIR ${CMAKE_SOURCE_DIR}/templates)
set(KB_TEMPLATES_C ${CMAKE_CURRENT_BINARY_DIR}/kb_report_templates.c)
add_custom_command(
  OUTPUT ${KB_TEMPLATES_C}
  COMMAND ${CMAKE_COMMAND} -DOUT=${KB_TEMPLATES_C}
          -DHTML=${KB_TEMPLATE_DIR}/report.html -DCSS=${KB_TEMPLATE_DIR}/report.css
          -DSTUDY=${KB_TEMPLATE_DIR}/study.html
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_templates.cmake
  DEPENDS ${KB_TEMPLATE_DIR}/report.html ${KB_TEMPLATE_DIR}/report.css
          ${KB_TEMPLATE_DIR}/study.html
          ${CMAKE_CURRENT_SOURCE_DIR}/embed_templates.cmake
  COMMENT "Embedding templates/report.html, study.html and report.css"
  VERBATIM)

add_library(kb_report STATIC
  kb_report.c
  kb_report_compare.c
  kb_report_data.c
  kb_report_doc.c
  kb_report_figures.c
  kb_report_html.c
  kb_report_validation.c
  kb_report_pdf.c
  kb_report_plot.c
  kb_report_study.c
  kb_report_template.c
  kb_report_util.c
  ${KB_TEMPLATES_C}
)
target_include_directories(kb_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_report
  PUBLIC kb_core kb_state PkgConfig::KB_CAIRO
  PRIVATE PkgConfig::KB_YAML ${KB_LIBM})
