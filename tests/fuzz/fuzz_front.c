/* fuzz_front.c — libFuzzer target over lex + parse + elaborate.
 *
 * Any input must end in a model or in diagnostics: never a crash, a hang or a leak. The problem
 * is named as if it lived in a folder that does not exist, so the library search reads nothing
 * from the machine. Build with `make fuzz`; tests/fuzz/replay.c replays the corpus in the tests.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "mpsim.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  mp_session *s = mp_session_new();
  mp_session_define(s, "tf=3");
  mp_session_load_text(s, "/nonexistent-fuzz-dir/input.dyn", (const char *)data, size);
  FILE *devnull = fopen("/dev/null", "w");
  if (devnull) {
    mp_session_print_diagnostics(s, devnull);
    mp_session_print_summary(s, devnull);
    mp_session_print_params(s, devnull);
    fclose(devnull);
  }
  mp_session_free(s);
  return 0;
}
