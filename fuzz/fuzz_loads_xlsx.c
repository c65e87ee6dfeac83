/* fuzz_loads_xlsx.c - the OrthoLoad workbook reader (kb_load_cycle_read on
 * an .xlsx file). Mutating the zip container itself mostly tests libzip's
 * CRC check, so the input is the worksheet XML (and, after the first NUL
 * byte, the shared-strings XML); the target packs it with a fixed workbook
 * and relationship part into a valid .xlsx whose sheet is Dat_HIGH100. */
#define _XOPEN_SOURCE 700
#include <stdio.h>
#include <string.h>

#include <zip.h>

#include "kb_fuzz.h"
#include "kb_loads.h"

static const char workbook[] =
    "<?xml version=\"1.0\" encoding=\"UTF-8\"?>"
    "<workbook xmlns=\"http://schemas.openxmlformats.org/spreadsheetml/2006/main\" "
    "xmlns:r=\"http://schemas.openxmlformats.org/officeDocument/2006/relationships\">"
    "<sheets><sheet name=\"Dat_HIGH100\" sheetId=\"1\" r:id=\"rId1\"/></sheets></workbook>";
static const char rels[] =
    "<?xml version=\"1.0\" encoding=\"UTF-8\"?>"
    "<Relationships xmlns=\"http://schemas.openxmlformats.org/package/2006/relationships\">"
    "<Relationship Id=\"rId1\" Type=\"http://schemas.openxmlformats.org/officeDocument/2006/"
    "relationships/worksheet\" Target=\"worksheets/sheet1.xml\"/></Relationships>";

static int add(zip_t *z, const char *name, const void *data, size_t len)
{
    zip_source_t *s = zip_source_buffer(z, data, len, 0);
    if (!s)
        return 0;
    if (zip_file_add(z, name, s, ZIP_FL_OVERWRITE) < 0) {
        zip_source_free(s);
        return 0;
    }
    return 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *dir = kb__fuzz_dir();
    if (!dir)
        return 0;
    char path[600];
    snprintf(path, sizeof path, "%s/input.xlsx", dir);
    const uint8_t *nul = memchr(data, 0, size);
    size_t sheet_len = nul ? (size_t)(nul - data) : size;
    int err_code = 0;
    zip_t *z = zip_open(path, ZIP_CREATE | ZIP_TRUNCATE, &err_code);
    if (!z)
        return 0;
    int ok = add(z, "xl/workbook.xml", workbook, sizeof workbook - 1) &&
             add(z, "xl/_rels/workbook.xml.rels", rels, sizeof rels - 1) &&
             add(z, "xl/worksheets/sheet1.xml", data, sheet_len) &&
             (!nul || add(z, "xl/sharedStrings.xml", nul + 1, size - sheet_len - 1));
    if (!ok || zip_close(z) != 0) {
        zip_discard(z);
        return 0;
    }
    kb_error err = {0};
    kb_load_cycle c;
    int rc = kb_load_cycle_read(path, NULL, &c, &err);
    kb__fuzz_report(rc, &err);
    if (rc == KB_OK)
        kb_load_cycle_free(&c);
    return 0;
}
