# The two commands: `make demo` runs the main job, `make test` the whole suite.
# Both set the environment up on first use (scripts/setup_env.sh).
.PHONY: demo test build

demo:
	./volviz demo --out out/demo

test:
	scripts/setup_env.sh
	.venv/bin/python -m pytest

build:
	scripts/setup_env.sh
	.venv/bin/python scripts/build_extension.py
