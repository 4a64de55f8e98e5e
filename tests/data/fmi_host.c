/* A minimal FMI 2.0 co-simulation host, as C/C++ masters load an FMU: dlopen the binary, instantiate,
 * set up, initialise, N steps of 10 ms, terminate, free, exit (usage: host LIB GUID RESOURCE_URI STEPS). */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <stdarg.h>
typedef void* fmi2Component;
typedef int fmi2Status;
typedef struct {
  void (*logger)(void*, const char*, fmi2Status, const char*, const char*, ...);
  void* (*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void*);
  void (*stepFinished)(void*, fmi2Status);
  void* componentEnvironment;
} fmi2CallbackFunctions;
static void logger(void* env, const char* name, fmi2Status st, const char* cat, const char* msg, ...) {
  va_list ap; va_start(ap, msg); fprintf(stderr, "[%s %d %s] ", name, st, cat); vfprintf(stderr, msg, ap); fprintf(stderr, "\n"); va_end(ap);
}
int main(int argc, char** argv) {
  if (argc < 5) { fprintf(stderr, "usage: host LIB GUID RESOURCE_URI STEPS\n"); return 2; }
  void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
  fmi2Component (*inst)(const char*, int, const char*, const char*, const fmi2CallbackFunctions*, int, int) = dlsym(lib, "fmi2Instantiate");
  fmi2Status (*setup)(fmi2Component, int, double, double, int, double) = dlsym(lib, "fmi2SetupExperiment");
  fmi2Status (*enter)(fmi2Component) = dlsym(lib, "fmi2EnterInitializationMode");
  fmi2Status (*exit_)(fmi2Component) = dlsym(lib, "fmi2ExitInitializationMode");
  fmi2Status (*step)(fmi2Component, double, double, int) = dlsym(lib, "fmi2DoStep");
  fmi2Status (*term)(fmi2Component) = dlsym(lib, "fmi2Terminate");
  void (*freei)(fmi2Component) = dlsym(lib, "fmi2FreeInstance");
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2Component c = inst("host", 1, argv[2], argv[3], &cb, 0, 1);
  if (!c) { fprintf(stderr, "instantiate failed\n"); return 4; }
  int st = setup(c, 0, 0.0, 0, 0, 0.0); st |= enter(c); st = exit_(c);
  printf("exit init: %d\n", st);
  int n = atoi(argv[4]); double t = 0.0;
  for (int k = 0; k < n; k++) { st = step(c, t, 0.01, 1); t += 0.01; if (st) { printf("step %d: %d\n", k, st); break; } }
  printf("steps done at t = %g\n", t);
  term(c); freei(c);
  printf("freed\n");
  return 0;
}
