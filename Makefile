# TriaxDEM front door. `make run`: deps + release build + the default triaxial test (the paper's bonded
# 1 MPa test, fast preset) into out/default (an earlier one there is replaced: --overwrite). `make test`: deps + tests.
JOBS ?= $(shell nproc)
.PHONY: run test deps release build-test bench clean sanitize-asan sanitize-tsan paper paper-fast

deps:
	@bash scripts/install-deps.sh

release: deps
	@cmake --preset release > /dev/null
	@cmake --build --preset release -j $(JOBS)

run: release
	./build/release/triax run --out out/default --overwrite

# The paper's figures (issue 6, scenarios/paper/): every scenario, one after the other with all
# threads; figures in out/paper*/figures/, numbers in out/paper*/results.json (paper.py prints both).
paper: release
	/usr/bin/python3 scenarios/paper/paper.py out/paper

paper-fast: release
	/usr/bin/python3 scenarios/paper/paper.py --fast out/paper-fast

build-test: deps
	@# the test preset and triax for the other instruction sets that test_cross_isa compares with
	@# (issue 14), side by side
	@bash scripts/build-test.sh $(JOBS)

test: build-test
	ctest --preset test -j $(JOBS)

bench: deps
	@cmake --preset bench > /dev/null
	@cmake --build --preset bench -j $(JOBS)

sanitize-asan: deps
	@cmake --preset asan > /dev/null
	@cmake --build --preset asan -j $(JOBS)
	ctest --preset asan -j $(JOBS)

sanitize-tsan: deps
	@cmake --preset tsan > /dev/null
	@cmake --build --preset tsan -j $(JOBS)
	ctest --preset tsan -j $(JOBS)

clean:
	rm -rf build
