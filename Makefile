# clustray set-up and checks. `make render` and `make test` are the README's two commands:
# each installs what is missing (Debian packages, as root or with sudo), then builds.

SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
APT_PACKAGES := libembree-dev libclang-dev clang libopenexr-dev openexr pkg-config unzip valgrind g++ fonts-dejavu-core
CARGO ?= cargo

.PHONY: deps render test lint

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
test: deps
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings
	$(CARGO) test --doc
	if $(CARGO) nextest --version >/dev/null 2>&1; then \
	  $(CARGO) nextest run --no-fail-fast; else $(CARGO) test --no-fail-fast; fi
