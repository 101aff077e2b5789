/* stdlib.c — the standard submodel library compiled into mpsim (language.md 4.3). It is the
 * last place `@NAME` is looked up, after the problem file, its folder, -L and MPSIM_PATH. */
#include "model.h"

const char mpsim_stdlib_text[] =
    ":: Integrator block: out = c * integral of in\n"
    "Int in,   ::input\n"
    "    out / ::output\n"
    "    c = 1; ::coefficient\n"
    "BI out = c*in;\n"
    "EO@;\n"
    "\n"
    ":: Differentiator block: out = c * d(in)/dt\n"
    "Dif in,   ::input\n"
    "    out / ::output\n"
    "    c = 1; ::coefficient\n"
    "BD out = c*in;\n"
    "EO@;\n"
    "\n"
    ":: Gain block: out = k * in\n"
    "Gain in, ::input\n"
    "     out / ::output\n"
    "     k = 1; ::gain\n"
    "BS out = k*in;\n"
    "EO@;\n";
