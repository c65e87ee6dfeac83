/* fuzz_mesh.c - mesh import (kb_mesh_import through assimp, then
 * kneebench's own checks). The first byte of the input picks the format by
 * extension (STL, OBJ, PLY, OFF); the rest is the file. */
#include <string.h>

#include "kb_fuzz.h"
#include "kb_geometry.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const char *const ext[] = {".stl", ".obj", ".ply", ".off"};
    if (size < 1)
        return 0;
    const char *path = kb__fuzz_file(data + 1, size - 1, ext[data[0] % 4]);
    if (!path)
        return 0;
    kb_mesh_component comp;
    memset(&comp, 0, sizeof comp);
    strncpy(comp.file, path, sizeof comp.file - 1);
    strcpy(comp.units, data[0] & 4 ? "m" : "mm");
    kb_error err = {0};
    kb_mesh m;
    int rc = kb_mesh_import(&comp, &m, &err);
    kb__fuzz_report(rc, &err);
    if (rc == KB_OK)
        kb_mesh_free(&m);
    return 0;
}
