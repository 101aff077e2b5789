/* util.h — small building blocks shared by every module: an arena allocator, growable arrays,
 * a string builder and case-insensitive string helpers.
 *
 * Ownership: everything allocated from an arena lives until arena_free(); growable arrays own
 * their buffer (free it with vec_free); strbuf owns its buffer (sb_free or sb_take).
 */
#ifndef MPSIM_UTIL_H
#define MPSIM_UTIL_H

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

/* ---- memory ---------------------------------------------------------------------------- */

void *xmalloc(size_t n);             /* aborts with a message when memory is exhausted */
void *xcalloc(size_t n, size_t size);
void *xrealloc(void *p, size_t n);
char *xstrdup(const char *s);
char *xstrndup(const char *s, size_t n);

typedef struct arena_block arena_block;
typedef struct arena {
  arena_block *head;
  size_t total;
} arena;

void arena_init(arena *a);
void arena_free(arena *a);
void *arena_alloc(arena *a, size_t n);           /* zeroed, aligned to 16 */
char *arena_strdup(arena *a, const char *s);
char *arena_strndup(arena *a, const char *s, size_t n);
char *arena_printf(arena *a, const char *fmt, ...) __attribute__((format(printf, 2, 3), nonnull(2)));

/* ---- growable arrays: a struct with fields `T *v; int n, cap;` ------------------------- */

#define VEC(T) \
  struct {     \
    T *v;      \
    int n;     \
    int cap;   \
  }
#define vec_push(vec, x)                                                     \
  do {                                                                       \
    if ((vec).n == (vec).cap) {                                              \
      (vec).cap = (vec).cap ? 2 * (vec).cap : 8;                             \
      (vec).v = xrealloc((vec).v, (size_t)(vec).cap * sizeof(*(vec).v));     \
    }                                                                        \
    (vec).v[(vec).n++] = (x);                                                \
  } while (0)
typedef VEC(double) dvec;
typedef VEC(int) ivec;

#define vec_free(vec)  \
  do {                 \
    free((vec).v);     \
    (vec).v = NULL;    \
    (vec).n = (vec).cap = 0; \
  } while (0)

/* ---- string builder --------------------------------------------------------------------- */

typedef struct strbuf {
  char *s;
  size_t len, cap;
} strbuf;

void sb_putc(strbuf *b, char c);
void sb_puts(strbuf *b, const char *s);
void sb_putn(strbuf *b, const char *s, size_t n);
void sb_printf(strbuf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3), nonnull(2)));
void sb_vprintf(strbuf *b, const char *fmt, va_list ap) __attribute__((nonnull(2)));
const char *sb_str(strbuf *b);       /* never NULL; valid until the next write */
char *sb_take(strbuf *b);            /* caller owns the result (free); the builder is reset */
void sb_free(strbuf *b);

/* ---- strings ------------------------------------------------------------------------------ */

int str_ieq(const char *a, const char *b);                 /* case-insensitive equality */
int str_ieqn(const char *a, const char *b, size_t n);      /* first n chars, case-insensitive */
uint32_t str_ihash(const char *s);                          /* case-insensitive FNV-1a */
uint32_t str_ihashn(const char *s, size_t n);
int str_edit_distance(const char *a, const char *b, int limit); /* case-insensitive; > limit => limit+1 */
void fmt_num(char *buf, size_t size, double v);             /* shortest %.*g that round-trips */
char *path_join(const char *dir, const char *name);         /* dir/name (name alone for no dir); caller frees */
/* Puts the finished temporary file tmp in place of path: removes an older path first, then
 * renames (docs/decisions.md 13). Returns 0, or -1 with errno set (tmp is left for the caller). */
int file_commit(const char *tmp, const char *path);

/* ---- case-insensitive string -> int map (open addressing) -------------------------------- */

typedef struct strmap {
  const char **keys;   /* not owned: keys must outlive the map (arena strings) */
  int *vals;
  uint32_t *hashes;
  int cap, count;
} strmap;

void strmap_init(strmap *m);
void strmap_free(strmap *m);
int strmap_get(const strmap *m, const char *key, int dflt);
/* Inserts when absent and returns -1; when present returns the existing value unchanged. */
int strmap_put(strmap *m, const char *key, int val);
void strmap_set(strmap *m, const char *key, int val);     /* insert or overwrite */

#endif
