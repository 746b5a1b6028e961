# facedome: the two commands of the README, and the steps they are made of.
# Every target brings a fresh machine to a working state by itself.
SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c

PYTHON ?= python3
UV := $(PYTHON) -m uv
BUILD := build
FW_BUILD := $(BUILD)/firmware
DEMO_OUT ?= demo-output

# Debian packages the project needs (firmware build and its unit tests).
DEB_PACKAGES := build-essential cmake ninja-build pkg-config libcmocka-dev

.PHONY: all deps env firmware test test-firmware test-python lint-imports demo clean

all: env firmware

deps:
	scripts/install-debian-packages.sh $(DEB_PACKAGES)
	@$(UV) --version >/dev/null 2>&1 || $(PYTHON) -m pip install -q "uv==0.13.15"

env: deps
	$(UV) sync --frozen

firmware: deps
	cmake -S firmware -B $(FW_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
	cmake --build $(FW_BUILD)

test-firmware: firmware
	ctest --test-dir $(FW_BUILD) --output-on-failure

lint-imports: env
	$(UV) run --frozen lint-imports

test-python: env firmware
	FACEDOME_FIRMWARE=$(CURDIR)/$(FW_BUILD)/native/facedome-fw $(UV) run --frozen pytest

test: test-firmware lint-imports test-python

demo: env firmware
	FACEDOME_FIRMWARE=$(CURDIR)/$(FW_BUILD)/native/facedome-fw $(UV) run --frozen dome demo --out $(DEMO_OUT)

clean:
	rm -rf $(BUILD) $(DEMO_OUT)
