# embed_templates.cmake - writes OUT, a C file holding the bytes of the HTML
# and CSS templates as NUL-terminated arrays (cmake -P, run by the build).
function(embed var file out_text)
  file(READ ${file} hex HEX)
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," hex "${hex}")
  string(REGEX REPLACE "(0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,)" "\\1\n  " hex "${hex}")
  set(${out_text} "const char ${var}[] = {\n  ${hex}0x00};\n" PARENT_SCOPE)
endfunction()
embed(kb__builtin_report_html ${HTML} html_c)
embed(kb__builtin_report_css ${CSS} css_c)
embed(kb__builtin_study_html ${STUDY} study_c)
file(WRITE ${OUT}.tmp "/* generated from templates/ by report/embed_templates.cmake: do not edit */\n${html_c}${css_c}${study_c}")
file(RENAME ${OUT}.tmp ${OUT})
