# dlsm-petsc: what a newcomer types.
#   make run    set up everything, then solve the default scene on 2 ranks
#   make test   set up everything, then run every test
#   make check  rustfmt, clippy (warnings denied), cargo doc (warnings denied)
#   make study  accuracy studies (minutes): docs/ACCURACY.md; make study-full for the large sizes
#   make bench  stage times, memory, bandwidth for 1e4..1e6 particles: docs/PERFORMANCE.md
#   make scaling  weak and strong scaling of the distributed layout on 1-8 ranks
SHELL := /bin/bash
.DEFAULT_GOAL := run

NP    ?= 2
CASE  ?= square_hole
ARGS  ?=
BIN   := target/release/dlsm-petsc
# Debian packages the build and the runs need (build.rs checks that the PETSc
# they give is the 32-bit-index, real, double build it binds to). OpenBLAS takes
# over libblas/liblapack through Debian's alternatives (MUMPS 3-5x faster).
# fonts-dejavu-core: DejaVu Sans, which build.rs embeds for the plots' text.
APT_PACKAGES := petsc-dev libmetis-dev libclang-dev pkg-config openmpi-bin libopenblas0-serial gcc python3 fonts-dejavu-core hdf5-tools
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

# mpirun refuses to run as root without these (CI runs as root).
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1

.PHONY: deps build run test verify check study study-full bench bench-full scaling clean

deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'install ok installed' || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "make deps: installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -q && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -q --no-install-recommends $$missing; \
	fi
	@command -v cargo >/dev/null || { echo "make deps: cargo not found; install Rust from https://rustup.rs" >&2; exit 1; }

build: deps
	cargo build --release --locked

run: deps build
	scripts/launch $(NP) $(BIN) -case $(CASE) $(ARGS)

test: deps build
	cargo test --release --locked

# The verification cases of tests/verification/ (also part of make test),
# with their table: case, measured, target, reference, result.
verify: deps build
	cargo test --release --locked --test verification -- --nocapture

check: deps
	cargo fmt --check
	cargo clippy --release --locked --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --release --locked --no-deps

study: deps build
	python3 scripts/study.py quick --np $(NP)

study-full: deps build
	python3 scripts/study.py full --np $(NP)

bench: deps build
	python3 scripts/bench.py quick

bench-full: deps build
	python3 scripts/bench.py full

# Weak (5e4 particles per rank) and strong (4e5) scaling of the distributed
# layout on 1, 2, 4 and 8 ranks (oversubscribed here), through the batch
# scripts; a table of times and the largest rank's memory, CSVs in docs/results.
scaling: deps build
	python3 scripts/scaling.py

clean:
	cargo clean
	rm -rf out
