# granperc: the three commands of the README, and a few more.
PY := /usr/bin/python3
OUT ?= demo_out

.PHONY: install demo test test-slow bench speed-accuracy speed-accuracy-run

install:            ## install YADE, the dependencies and granperc (needs root; quick when all is there)
	bash install.sh

demo: install       ## install what is missing, a small YADE campaign (granperc campaign run, 2 workers), its analysis and figures
	bash scripts/demo.sh $(OUT)

test: install       ## install what is missing, then the default test suite (real YADE runs; about 13 minutes on 2 cores)
	$(PY) -m pytest -q

test-slow: install  ## the long runs too (paper-scale checks, large benchmarks)
	$(PY) -m pytest -q -m "slow or not slow"

bench:              ## the analysis benchmarks, written to docs/benchmarks.md
	$(PY) benchmarks/analysis.py

speed-accuracy:     ## charts + docs/speed-accuracy.md from the committed sweep records (no YADE; ~1 min)
	$(PY) benchmarks/speed_accuracy.py report

speed-accuracy-run: ## continue the DEM speed/accuracy sweep (resumable, on the campaign engine, 2 workers; hours)
	$(PY) benchmarks/speed_accuracy.py run
	$(PY) benchmarks/speed_accuracy.py report
