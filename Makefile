# Two commands set everything up on a fresh machine: `make demo` and `make test`.
# Each creates .venv on first use and reinstalls when pyproject.toml changes.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow lint bench reproduce clean check-threejs check-blender xvfb glslang chromium

# The Khronos glTF validator (npm, pinned in tools/package-lock.json) for the export tests.
NODE_STAMP := tools/node_modules/.installed

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev,image,viewer]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/leafwind render --output leafwind-demo.mp4 --duration 10 --fps 30 \
		--size 1280x720 --poster leafwind-demo.png

lint: $(STAMP)
	$(BIN)/ruff check src tests bench

$(NODE_STAMP): tools/package.json tools/package-lock.json
	cd tools && npm ci --no-audit --no-fund --loglevel=error
	touch $(NODE_STAMP)

# Xvfb + xdotool (Debian) for the viewer tests: apt-get update only when the install needs
# it; never fatal (without them the viewer tests skip and say why).
xvfb:
	@if ! command -v Xvfb >/dev/null 2>&1 || ! command -v xdotool >/dev/null 2>&1; then \
		apt-get install -y -q xvfb xdotool >/dev/null 2>&1 || \
		{ apt-get update -q >/dev/null 2>&1 && apt-get install -y -q xvfb xdotool >/dev/null 2>&1; } || \
		echo "note: could not install xvfb/xdotool; the viewer tests will be skipped"; \
	fi

# glslangValidator (Debian's glslang-tools): the GLSL 3.30 / ES 3.00 checks of the shader
# files (tests/render/test_glsl.py); never fatal (without it those checks skip and say why).
glslang:
	@if ! command -v glslangValidator >/dev/null 2>&1; then \
		apt-get install -y -q glslang-tools >/dev/null 2>&1 || \
		{ apt-get update -q >/dev/null 2>&1 && apt-get install -y -q glslang-tools >/dev/null 2>&1; } || \
		echo "note: could not install glslang-tools; the GLSL validator checks will be skipped"; \
	fi

# Debian's headless Chromium (chromium-headless-shell, else chromium) for the web page's tests
# (tests/web/: SwiftShader WebGL2, no GPU); never fatal (without it those tests skip and say
# why).
chromium:
	@if ! command -v chromium-headless-shell >/dev/null 2>&1 && ! command -v chromium >/dev/null 2>&1; then \
		apt-get install -y -q chromium-headless-shell >/dev/null 2>&1 || \
		{ apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium-headless-shell >/dev/null 2>&1; } || \
		apt-get install -y -q chromium >/dev/null 2>&1 || \
		echo "note: could not install chromium-headless-shell or chromium; the web page tests will be skipped"; \
	fi

test: lint $(NODE_STAMP) xvfb glslang chromium
	$(BIN)/python -m pytest

# three.js's GLTFLoader in headless Chromium (apt-get install chromium-headless-shell):
# export a 200-leaf canopy, play the clip 1 s, save out/threejs.png. Not part of `make test`.
check-threejs: $(STAMP) $(NODE_STAMP)
	mkdir -p out
	printf '[layout]\nkind = "canopy"\ncount = 200\n' > out/threejs-canopy.toml
	$(BIN)/leafwind export out/threejs-canopy.toml -o out/threejs.glb --duration 2 --texture-size 256
	node tools/threejs_check.mjs out/threejs.glb out/threejs.png

# Blender's own glTF importer (Debian: apt-get install blender python3-numpy): export a
# 16-leaf canopy with the poses leafwind computes beside it (out/blender.json), import it in
# Blender headless, compare hierarchy, keyframes and world matrices; prints a VERDICT line.
# A separate target, not part of `make test`: Blender is a large install that CI does not need.
check-blender: $(STAMP)
	mkdir -p out
	$(BIN)/python tools/blender_expect.py out/blender.glb
	blender -b --factory-startup --python-exit-code 1 --python tools/blender_check.py \
		-- out/blender.glb

bench: $(STAMP)
	$(BIN)/python -m bench

# The tests marked slow (longer statistical runs, the whole reproduction), not in `make test`.
test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

# docs/reproduction.md and its figures, from fixed seeds (about half a minute here).
reproduce: $(STAMP)
	$(BIN)/python -m leafwind.reproduce docs

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info src/*.egg-info
