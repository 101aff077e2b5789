/* util.c — arena, string builder, case-insensitive strings and maps (see util.h). */
#include "util.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* ---- memory ---------------------------------------------------------------------------- */

static void out_of_memory(size_t n) {
  fprintf(stderr, "mpsim: out of memory (%zu bytes)\n", n);
  abort();
}

void *xmalloc(size_t n) {
  void *p = malloc(n ? n : 1);
  if (!p) out_of_memory(n);
  return p;
}

void *xcalloc(size_t n, size_t size) {
  void *p = calloc(n ? n : 1, size ? size : 1);
  if (!p) out_of_memory(n * size);
  return p;
}

void *xrealloc(void *p, size_t n) {
  void *q = realloc(p, n ? n : 1);
  if (!q) out_of_memory(n);
  return q;
}

char *xstrdup(const char *s) { return xstrndup(s, strlen(s)); }

char *xstrndup(const char *s, size_t n) {
  char *d = xmalloc(n + 1);
  memcpy(d, s, n);
  d[n] = 0;
  return d;
}

struct arena_block {
  arena_block *next;
  size_t used, size;
  _Alignas(16) unsigned char data[];
};

void arena_init(arena *a) {
  a->head = NULL;
  a->total = 0;
}

void arena_free(arena *a) {
  arena_block *b = a->head;
  while (b) {
    arena_block *next = b->next;
    free(b);
    b = next;
  }
  a->head = NULL;
  a->total = 0;
}

void *arena_alloc(arena *a, size_t n) {
  n = (n + 15) & ~(size_t)15;
  arena_block *b = a->head;
  if (!b || b->size - b->used < n) {
    size_t size = 64 * 1024;
    if (a->total > size) size = a->total < ((size_t)16 << 20) ? a->total : ((size_t)16 << 20);
    if (size < n) size = n;
    b = xmalloc(sizeof(arena_block) + size);
    b->used = 0;
    b->size = size;
    b->next = a->head;
    a->head = b;
    a->total += size;
  }
  void *p = b->data + b->used;
  b->used += n;
  memset(p, 0, n);
  return p;
}

char *arena_strndup(arena *a, const char *s, size_t n) {
  char *d = arena_alloc(a, n + 1);
  memcpy(d, s, n);
  d[n] = 0;
  return d;
}

char *arena_strdup(arena *a, const char *s) { return arena_strndup(a, s, strlen(s)); }

char *arena_printf(arena *a, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  char small[256];
  int n = vsnprintf(small, sizeof small, fmt, ap);
  va_end(ap);
  if (n < 0) n = 0;
  char *d = arena_alloc(a, (size_t)n + 1);
  if ((size_t)n < sizeof small) {
    memcpy(d, small, (size_t)n + 1);
  } else {
    va_start(ap, fmt);
    vsnprintf(d, (size_t)n + 1, fmt, ap);
    va_end(ap);
  }
  return d;
}

/* ---- string builder --------------------------------------------------------------------- */

static void sb_reserve(strbuf *b, size_t extra) {
  if (b->len + extra + 1 <= b->cap) return;
  size_t cap = b->cap ? b->cap : 64;
  while (cap < b->len + extra + 1) cap *= 2;
  b->s = xrealloc(b->s, cap);
  b->cap = cap;
}

void sb_putn(strbuf *b, const char *s, size_t n) {
  sb_reserve(b, n);
  memcpy(b->s + b->len, s, n);
  b->len += n;
  b->s[b->len] = 0;
}

void sb_putc(strbuf *b, char c) { sb_putn(b, &c, 1); }
void sb_puts(strbuf *b, const char *s) { sb_putn(b, s, strlen(s)); }

void sb_vprintf(strbuf *b, const char *fmt, va_list ap) {
  va_list ap2;
  va_copy(ap2, ap);
  int n = vsnprintf(NULL, 0, fmt, ap2);
  va_end(ap2);
  if (n <= 0) return;
  sb_reserve(b, (size_t)n);
  vsnprintf(b->s + b->len, (size_t)n + 1, fmt, ap);
  b->len += (size_t)n;
}

void sb_printf(strbuf *b, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  sb_vprintf(b, fmt, ap);
  va_end(ap);
}

const char *sb_str(strbuf *b) { return b->s ? b->s : ""; }

char *sb_take(strbuf *b) {
  char *s = b->s ? b->s : xstrdup("");
  b->s = NULL;
  b->len = b->cap = 0;
  return s;
}

void sb_free(strbuf *b) {
  free(b->s);
  b->s = NULL;
  b->len = b->cap = 0;
}

/* ---- strings ------------------------------------------------------------------------------ */

int str_ieq(const char *a, const char *b) {
  for (; *a && *b; a++, b++)
    if (tolower((unsigned char)*a) != tolower((unsigned char)*b)) return 0;
  return *a == *b;
}

int str_ieqn(const char *a, const char *b, size_t n) {
  for (size_t i = 0; i < n; i++) {
    int ca = tolower((unsigned char)a[i]), cb = tolower((unsigned char)b[i]);
    if (ca != cb) return 0;
    if (!ca) return 1;
  }
  return 1;
}

uint32_t str_ihashn(const char *s, size_t n) {
  uint32_t h = 2166136261u;
  for (size_t i = 0; i < n && s[i]; i++) {
    h ^= (uint32_t)tolower((unsigned char)s[i]);
    h *= 16777619u;
  }
  return h;
}

uint32_t str_ihash(const char *s) { return str_ihashn(s, (size_t)-1); }

int str_edit_distance(const char *a, const char *b, int limit) {
  size_t la = strlen(a), lb = strlen(b);
  if (la > 64 || lb > 64) return limit + 1;
  if ((la > lb ? la - lb : lb - la) > (size_t)limit) return limit + 1;
  int prev[65], cur[65];
  for (size_t j = 0; j <= lb; j++) prev[j] = (int)j;
  for (size_t i = 1; i <= la; i++) {
    cur[0] = (int)i;
    int best = cur[0];
    for (size_t j = 1; j <= lb; j++) {
      int cost = tolower((unsigned char)a[i - 1]) != tolower((unsigned char)b[j - 1]);
      int v = prev[j - 1] + cost;
      if (prev[j] + 1 < v) v = prev[j] + 1;
      if (cur[j - 1] + 1 < v) v = cur[j - 1] + 1;
      cur[j] = v;
      if (v < best) best = v;
    }
    if (best > limit) return limit + 1;
    memcpy(prev, cur, sizeof(int) * (lb + 1));
  }
  return prev[lb] > limit ? limit + 1 : prev[lb];
}

void fmt_num(char *buf, size_t size, double v) {
  /* the shortest precision that reads back. When some p <= 15 digits D do, v lies within half an
   * ulp (1.1e-16 relative) of D, far inside half a unit of the 15th digit, so %.15g prints D
   * followed by zeros, which %g drops: 15 gives the shortest whenever it reads back at all; else
   * 16, else 17 (which always does). */
  int prec = 15;
  for (; prec < 17; prec++) {
    snprintf(buf, size, "%.*g", prec, v);
    if (strtod(buf, NULL) == v) break;
  }
  if (prec == 17) snprintf(buf, size, "%.*g", prec, v);
  /* 890 rather than 8.9e+02: show whole digits up to 15 without an exponent */
  double a = fabs(v);
  if (strchr(buf, 'e') && a >= 1 && a < 1e15) {
    int digits = (int)floor(log10(a)) + 1;
    snprintf(buf, size, "%.*g", digits > prec ? digits : prec, v);
  }
}

int file_commit(const char *tmp, const char *path) {
  /* rename(2) alone would replace path atomically, but on ext4 replacing an existing file by
   * rename makes the kernel write the new file's data out first (auto_da_alloc): 0.2-1 ms per
   * file, more than writing it. Removing the old one first avoids that; the file is still never
   * seen half written, only absent for the moment between the two calls. */
  if (unlink(path) != 0 && errno != ENOENT) return -1;
  return rename(tmp, path);
}

char *path_join(const char *dir, const char *name) {
  strbuf b = {0};
  if (dir && *dir) {
    sb_puts(&b, dir);
    if (dir[strlen(dir) - 1] != '/') sb_putc(&b, '/');
  }
  sb_puts(&b, name);
  return sb_take(&b);
}

/* ---- map ----------------------------------------------------------------------------------- */

void strmap_init(strmap *m) { memset(m, 0, sizeof *m); }

void strmap_free(strmap *m) {
  free(m->keys);
  free(m->vals);
  free(m->hashes);
  memset(m, 0, sizeof *m);
}

static int strmap_slot(const strmap *m, const char *key, uint32_t h) {
  uint32_t mask = (uint32_t)m->cap - 1;
  for (uint32_t i = h & mask;; i = (i + 1) & mask) {
    if (!m->keys[i]) return (int)i;
    if (m->hashes[i] == h && str_ieq(m->keys[i], key)) return (int)i;
  }
}

static void strmap_grow(strmap *m) {
  strmap old = *m;
  m->cap = old.cap ? old.cap * 2 : 16;
  m->keys = xcalloc((size_t)m->cap, sizeof *m->keys);
  m->vals = xcalloc((size_t)m->cap, sizeof *m->vals);
  m->hashes = xcalloc((size_t)m->cap, sizeof *m->hashes);
  for (int i = 0; i < old.cap; i++) {
    if (!old.keys[i]) continue;
    int s = strmap_slot(m, old.keys[i], old.hashes[i]);
    m->keys[s] = old.keys[i];
    m->vals[s] = old.vals[i];
    m->hashes[s] = old.hashes[i];
  }
  free(old.keys);
  free(old.vals);
  free(old.hashes);
}

int strmap_get(const strmap *m, const char *key, int dflt) {
  if (!m->cap) return dflt;
  int s = strmap_slot(m, key, str_ihash(key));
  return m->keys[s] ? m->vals[s] : dflt;
}

int strmap_put(strmap *m, const char *key, int val) {
  if (2 * (m->count + 1) > m->cap) strmap_grow(m);
  uint32_t h = str_ihash(key);
  int s = strmap_slot(m, key, h);
  if (m->keys[s]) return m->vals[s];
  m->keys[s] = key;
  m->vals[s] = val;
  m->hashes[s] = h;
  m->count++;
  return -1;
}

void strmap_set(strmap *m, const char *key, int val) {
  if (2 * (m->count + 1) > m->cap) strmap_grow(m);
  uint32_t h = str_ihash(key);
  int s = strmap_slot(m, key, h);
  if (!m->keys[s]) {
    m->keys[s] = key;
    m->hashes[s] = h;
    m->count++;
  }
  m->vals[s] = val;
}
