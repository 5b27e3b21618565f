/* The registration interface of LAMMPS's PLUGIN package, declared here because the
   PyPI wheel does not ship its header. The layout is the one LAMMPS's plugin loader
   (src/PLUGIN/plugin.cpp, version 22 Jul 2025) reads: five strings, a creator and the
   dlopen handle. A plugin exports lammpsplugin_init(), which fills one such record per
   style and hands it to the loader's register function. */
#ifndef CORESHELL_LAMMPSPLUGIN_ABI_H
#define CORESHELL_LAMMPSPLUGIN_ABI_H

extern "C" {
typedef void *(coreshell_plugin_factory1)(void *);
typedef void *(coreshell_plugin_factory2)(void *, int, char **);

typedef struct {
  const char *version;    // LAMMPS version the plugin was built for
  const char *style;      // "bond", "fix", ...
  const char *name;       // the style's name in an input deck
  const char *info;
  const char *author;
  union {
    coreshell_plugin_factory1 *v1;    // pair, bond, ... and commands
    coreshell_plugin_factory2 *v2;    // fix, compute, region
  } creator;
  void *handle;
} coreshell_plugin_t;

typedef void (*coreshell_plugin_regfunc)(coreshell_plugin_t *, void *);

void lammpsplugin_init(void *lmp, void *handle, void *regfunc);
}

#endif
