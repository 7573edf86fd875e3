# granperc: the three commands of the README, and a few more.
PY := /usr/bin/python3
OUT ?= demo_out

.PHONY: install demo test test-slow bench

install:            ## install YADE, the dependencies and granperc (needs root)
	bash install.sh

demo:               ## run a small scene with YADE, then analyse its states, ending in figures
	bash scripts/demo.sh $(OUT)

test:               ## the default test suite (real YADE runs included; about 2 minutes on 2 cores)
	$(PY) -m pytest -q

test-slow:          ## the long runs too (paper-scale checks, large benchmarks)
	$(PY) -m pytest -q -m "slow or not slow"

bench:              ## the analysis benchmarks, written to docs/benchmarks.md
	$(PY) benchmarks/analysis.py
