// LD_PRELOAD shim for Debian 12's linux.uml (6.1) on hosts whose XSAVE area is larger than the
// fixed buffer UML was built with (AVX-512 + AMX: 11008 bytes on the host, 2696 in UML).
//
// UML saves and restores its guest processes' FP state with
// ptrace(PTRACE_GETREGSET / PTRACE_SETREGSET, pid, NT_X86_XSTATE, iov). The host kernel refuses a
// SETREGSET of a partial XSAVE area (EFAULT), and UML panics ("ptrace set fp regs failed, errno =
// 14"). Upstream UML sizes its buffer at run time; this does the same from the outside:
//  - GETREGSET: read the whole area into a large buffer and hand UML the prefix it asked for;
//  - SETREGSET: read the whole area, overlay UML's prefix on it, write the whole area back.
// The prefix UML keeps holds the legacy area, the XSAVE header and every component below AMX, so
// the state it manages round-trips unchanged; the AMX tiles it does not know are kept as the host
// had them. Every other ptrace request goes straight through. Built at test time by
// tools/with-vcan and preloaded into linux.uml only (the guest's own processes do not inherit it).
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <sys/ptrace.h>
#include <sys/types.h>
#include <sys/uio.h>

#ifndef NT_X86_XSTATE
#define NT_X86_XSTATE 0x202
#endif

typedef long (*ptrace_fn)(int, pid_t, void*, void*);

// 64 KiB: larger than any XSAVE area an x86 CPU defines today (AMX brings it to about 11 KiB).
// UML calls ptrace from one thread, so one buffer is enough.
static unsigned char whole_area[64 * 1024] __attribute__((aligned(64)));

static ptrace_fn real_ptrace(void) {
  static ptrace_fn fn;
  if (fn == NULL) fn = (ptrace_fn)dlsym(RTLD_NEXT, "ptrace");
  return fn;
}

// Reads the whole XSAVE area of pid into whole_area; returns its size, or -1 with errno set.
static long read_whole_area(pid_t pid) {
  struct iovec whole = {whole_area, sizeof whole_area};
  if (real_ptrace()(PTRACE_GETREGSET, pid, (void*)(long)NT_X86_XSTATE, &whole) < 0) return -1;
  return (long)whole.iov_len;
}

long ptrace(enum __ptrace_request request, ...) {
  va_list args;
  va_start(args, request);
  pid_t pid = va_arg(args, pid_t);
  void* addr = va_arg(args, void*);
  void* data = va_arg(args, void*);
  va_end(args);

  if ((request != PTRACE_GETREGSET && request != PTRACE_SETREGSET) || (long)addr != NT_X86_XSTATE ||
      data == NULL) {
    return real_ptrace()((int)request, pid, addr, data);
  }
  struct iovec* uml = data;
  long whole_len = read_whole_area(pid);
  if (whole_len < 0) return -1;
  size_t part = uml->iov_len < (size_t)whole_len ? uml->iov_len : (size_t)whole_len;
  if (request == PTRACE_GETREGSET) {
    memcpy(uml->iov_base, whole_area, part);
    uml->iov_len = part;
    return 0;
  }
  memcpy(whole_area, uml->iov_base, part);
  struct iovec whole = {whole_area, (size_t)whole_len};
  return real_ptrace()(PTRACE_SETREGSET, pid, (void*)(long)NT_X86_XSTATE, &whole);
}
