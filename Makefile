# sphfsi: `make run` runs the default case, `make test` runs the tests. Both set up first.
PY := .venv/bin/python
SPHFSI := .venv/bin/sphfsi
DEFAULT_CASE ?= cases/quickstart
# make validate REUSE=1: check the runs already recorded in docs/runs (same configuration)
# instead of repeating them; REUSE=only also skips the validations that would need a new run.
REUSE ?= 0
# OpenMPI refuses to run as root unless told; CI and these machines run as root.
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_rmaps_base_oversubscribe := 1
# Generated, specialised Numba kernels and their on-disk cache.
export SPHFSI_KERNEL_CACHE ?= $(HOME)/.cache/sphfsi/kernels

.PHONY: setup run test validate bench lint clean

setup:
	@bash tools/setup.sh

run: setup
	$(SPHFSI) run $(DEFAULT_CASE) --force

test: setup
	$(PY) -m pytest -m "not validate" -q

validate: setup
	SPHFSI_REUSE_RUNS=$(REUSE) $(PY) -m pytest -m validate -q -p no:cacheprovider tests
	$(PY) -m coupling.validation_report

bench: setup
	$(PY) bench/run_bench.py

lint: setup
	.venv/bin/ruff check fluid structure coupling meshes tests bench

clean:
	rm -rf cases/*/output cases/*/sweep bench/out
