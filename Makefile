# clustray set-up and checks. `make render` and `make test` are the README's two commands:
# each installs what is missing (Debian packages, as root or with sudo), then builds.

SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
APT_PACKAGES := libembree-dev libclang-dev clang libopenexr-dev openexr pkg-config unzip valgrind g++ fonts-dejavu-core cmake \
	libopenmpi-dev openmpi-bin
CARGO ?= cargo

.PHONY: deps render test lint lib install uninstall

# Installs the Debian packages that are not installed yet (apt-get update only if needed).
deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi
	@command -v $(CARGO) >/dev/null || { echo "cargo not found: install Rust (https://rustup.rs)"; exit 1; }

# Renders the bundled Cornell box to cornell.png.
render: deps
	$(CARGO) run --release --bin clustray -- render scenes/cornell-box.obj --spp 64 --out cornell.png --exr cornell.exr

# Runs the whole test suite: formatting, lints, unit + integration tests, doctests.
# Where OpenMPI is installed (`deps` installs it) the tests run with the `mpi` feature: its
# binary is the plain one unless started by mpirun, and tests/mpi.rs runs it under mpirun (one
# build of the tests instead of two); lints run without and with it. Without OpenMPI the
# feature is left out. (Expanded when the recipe runs, after `deps`.) The library is also linted
# alone and, with the command line and the C ABI, without the `bvh` feature.
MPI_FEATURES = $(shell command -v mpicc >/dev/null 2>&1 && echo --features mpi)
test: deps
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings
	$(if $(MPI_FEATURES),$(CARGO) clippy --all-targets $(MPI_FEATURES) -- -D warnings)
	$(CARGO) clippy --lib --no-default-features -- -D warnings
	$(CARGO) clippy --lib --bins --no-default-features --features cli,capi -- -D warnings
	$(CARGO) test --doc
	if $(CARGO) nextest --version >/dev/null 2>&1; then \
	  $(CARGO) nextest run $(MPI_FEATURES) --no-fail-fast; \
	else $(CARGO) test $(MPI_FEATURES) --no-fail-fast; fi

# Installing the C library as a system library: libclustray.so.VERSION with its SONAME link
# libclustray.so.ABI and the link-time name libclustray.so, include/clustray.h, a pkg-config
# file and a CMake package (imported target clustray::clustray).
#
#   make lib && sudo make install            # PREFIX=/usr/local, LIBDIR=PREFIX/lib
#   make install PREFIX=$HOME/.local         # no root needed
#   make install DESTDIR=/tmp/stage PREFIX=/usr LIBDIR=/usr/lib/x86_64-linux-gnu   # packaging
#   make uninstall (with the same PREFIX/LIBDIR/DESTDIR) removes exactly those files.
#
# A plain Makefile over `cargo build --release`, not cargo-c's `cargo cinstall`: cargo-c is
# itself a large crate (it builds cargo as a library) that CI would compile on every run, it
# would generate a second header with its own cbindgen run beside the committed, tested
# include/clustray.h, and what it adds here (a SONAME, a .pc file, symlinks) is a few lines.
# The ABI version comes from CLUSTRAY_ABI_VERSION in include/clustray.h (build.rs reads it
# there too, for the SONAME) and VERSION from the package version in Cargo.toml.
PREFIX ?= /usr/local
LIBDIR ?= $(PREFIX)/lib
INCLUDEDIR ?= $(PREFIX)/include
PKGCONFIGDIR ?= $(LIBDIR)/pkgconfig
CMAKEDIR ?= $(LIBDIR)/cmake/clustray
DESTDIR ?=
LDCONFIG ?= ldconfig
VERSION := $(shell sed -n '/^\[package\]/,/^\[/s/^version = "\(.*\)"/\1/p' Cargo.toml)
ABI_VERSION := $(shell sed -n 's/^\#define CLUSTRAY_ABI_VERSION \([0-9][0-9]*\)$$/\1/p' include/clustray.h)
TARGET_DIR ?= $(or $(CARGO_TARGET_DIR),target)
RELEASE_LIB := $(TARGET_DIR)/release/libclustray.so
# The library installed; SHARED_LIB=path installs one built otherwise (tests/install.rs installs
# the one its own test build made).
SHARED_LIB ?= $(RELEASE_LIB)
RUST_SOURCES := $(shell find src sys/src -name '*.rs') build.rs sys/build.rs Cargo.toml \
	Cargo.lock sys/Cargo.toml include/clustray.h
INSTALLED := $(LIBDIR)/libclustray.so.$(VERSION) $(LIBDIR)/libclustray.so.$(ABI_VERSION) \
	$(LIBDIR)/libclustray.so $(INCLUDEDIR)/clustray.h $(PKGCONFIGDIR)/clustray.pc \
	$(CMAKEDIR)/clustrayConfig.cmake $(CMAKEDIR)/clustrayConfigVersion.cmake
# In clustray.pc, directories under PREFIX are written as ${prefix}/... .
pc_dir = $(patsubst $(PREFIX)/%,$${prefix}/%,$(1))

# Builds the release library (cargo decides what is stale).
lib:
	$(CARGO) build --release --lib

# Rebuilt only when a source is newer, so `sudo make install` after `make lib` needs no cargo.
$(RELEASE_LIB): $(RUST_SOURCES)
	@command -v $(CARGO) >/dev/null || { echo "$@ is missing or older than the sources," \
	  "and $(CARGO) is not on PATH: run 'make lib' first (as yourself), then install"; exit 1; }
	$(CARGO) build --release --lib

install: $(SHARED_LIB)
	@test -n "$(VERSION)" || { echo "no [package] version found in Cargo.toml"; exit 1; }
	@test -n "$(ABI_VERSION)" || { echo "no CLUSTRAY_ABI_VERSION in include/clustray.h"; exit 1; }
	@for d in "$(PREFIX)" "$(LIBDIR)" "$(INCLUDEDIR)" "$(PKGCONFIGDIR)" "$(CMAKEDIR)"; do \
	  case "$$d" in /*) ;; *) echo "install directories must be absolute: '$$d'"; exit 1;; esac; \
	done
	install -d "$(DESTDIR)$(LIBDIR)" "$(DESTDIR)$(INCLUDEDIR)" "$(DESTDIR)$(PKGCONFIGDIR)" \
	  "$(DESTDIR)$(CMAKEDIR)"
	install -m 755 "$(SHARED_LIB)" "$(DESTDIR)$(LIBDIR)/libclustray.so.$(VERSION)"
	ln -sfn "libclustray.so.$(VERSION)" "$(DESTDIR)$(LIBDIR)/libclustray.so.$(ABI_VERSION)"
	ln -sfn "libclustray.so.$(ABI_VERSION)" "$(DESTDIR)$(LIBDIR)/libclustray.so"
	install -m 644 include/clustray.h "$(DESTDIR)$(INCLUDEDIR)/clustray.h"
	sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@LIBDIR@|$(call pc_dir,$(LIBDIR))|' \
	  -e 's|@INCLUDEDIR@|$(call pc_dir,$(INCLUDEDIR))|' -e 's|@VERSION@|$(VERSION)|' \
	  clustray.pc.in > "$(DESTDIR)$(PKGCONFIGDIR)/clustray.pc.tmp"
	mv -f "$(DESTDIR)$(PKGCONFIGDIR)/clustray.pc.tmp" "$(DESTDIR)$(PKGCONFIGDIR)/clustray.pc"
	sed -e "s|@CMAKEDIR_TO_LIBDIR@|$$(realpath -m -s --relative-to="$(CMAKEDIR)" "$(LIBDIR)")|" \
	  -e "s|@CMAKEDIR_TO_INCLUDEDIR@|$$(realpath -m -s --relative-to="$(CMAKEDIR)" "$(INCLUDEDIR)")|" \
	  -e 's|@VERSION@|$(VERSION)|g' -e 's|@ABI_VERSION@|$(ABI_VERSION)|g' \
	  cmake/clustrayConfig.cmake.in > "$(DESTDIR)$(CMAKEDIR)/clustrayConfig.cmake.tmp"
	mv -f "$(DESTDIR)$(CMAKEDIR)/clustrayConfig.cmake.tmp" "$(DESTDIR)$(CMAKEDIR)/clustrayConfig.cmake"
	sed -e 's|@VERSION@|$(VERSION)|g' -e 's|@VERSION_MAJOR@|$(word 1,$(subst ., ,$(VERSION)))|' \
	  -e 's|@VERSION_MINOR@|$(word 2,$(subst ., ,$(VERSION)))|' \
	  -e "s|@SIZEOF_VOID_P@|$$(($$(getconf LONG_BIT) / 8))|g" \
	  cmake/clustrayConfigVersion.cmake.in > "$(DESTDIR)$(CMAKEDIR)/clustrayConfigVersion.cmake.tmp"
	mv -f "$(DESTDIR)$(CMAKEDIR)/clustrayConfigVersion.cmake.tmp" \
	  "$(DESTDIR)$(CMAKEDIR)/clustrayConfigVersion.cmake"
	@# The loader finds a new library in /usr/local/lib only through its cache.
	@if [ -z "$(DESTDIR)" ] && [ "$$(id -u)" = 0 ] && command -v $(LDCONFIG) >/dev/null; then \
	  echo $(LDCONFIG); $(LDCONFIG); fi

uninstall:
	rm -f $(foreach f,$(INSTALLED),"$(DESTDIR)$(f)")
	@# The CMake package directory is clustray's own; the others are shared.
	@if [ -d "$(DESTDIR)$(CMAKEDIR)" ]; then rmdir "$(DESTDIR)$(CMAKEDIR)" || true; fi
	@if [ -z "$(DESTDIR)" ] && [ "$$(id -u)" = 0 ] && command -v $(LDCONFIG) >/dev/null; then \
	  echo $(LDCONFIG); $(LDCONFIG); fi
