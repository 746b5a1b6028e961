"""The committed dictionary.py must be what generate.py makes of commands.toml."""

from __future__ import annotations

import importlib.util
import pathlib

from dome_host.protocol import dictionary

ROOT = pathlib.Path(__file__).resolve().parents[2]
GENERATOR = ROOT / "firmware" / "protocol" / "generate.py"
COMMITTED = ROOT / "host" / "src" / "dome_host" / "protocol" / "dictionary.py"


def load_generator():
    spec = importlib.util.spec_from_file_location("facedome_protocol_generate", GENERATOR)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_dictionary_is_not_stale(tmp_path):
    gen = load_generator()
    out = tmp_path / "dictionary.py"
    assert gen.main(["--python-out", str(out)]) == 0
    assert out.read_text() == COMMITTED.read_text(), (
        "host/src/dome_host/protocol/dictionary.py is stale: run "
        "python3 firmware/protocol/generate.py --python-out host/src/dome_host/protocol/dictionary.py")


def test_hash_is_of_the_meaning_not_the_layout(tmp_path):
    gen = load_generator()
    text = (ROOT / "firmware" / "protocol" / "commands.toml").read_text()
    reformatted = tmp_path / "commands.toml"
    reformatted.write_text("# another comment\n\n" + text.replace(" = ", "="))
    assert gen.schema_hash(gen.load(reformatted)) == dictionary.SCHEMA_HASH
    changed = tmp_path / "changed.toml"
    changed.write_text(text.replace("max_led_on_us = 250000", "max_led_on_us = 250001"))
    assert gen.schema_hash(gen.load(changed)) != dictionary.SCHEMA_HASH


def test_c_output_carries_the_same_hash(tmp_path):
    gen = load_generator()
    assert gen.main(["--c-out", str(tmp_path)]) == 0
    header = (tmp_path / "proto_gen.h").read_text()
    assert f"#define SCHEMA_HASH 0x{dictionary.SCHEMA_HASH:08x}u" in header
    assert f"#define PROTOCOL_VERSION {dictionary.PROTOCOL_VERSION}u" in header


def test_tables_are_consistent():
    ids = [c["id"] for c in dictionary.COMMANDS.values()] + [m["id"] for m in dictionary.MESSAGES.values()]
    assert len(ids) == len(set(ids))
    for name in ("heartbeat_lost", "led_on_time", "flash_rate", "estop", "vacuum_limit",
                 "watchdog", "host_request"):
        assert name in {n for n, _ in dictionary.SHUTDOWN_REASONS.values()}
    for c in dictionary.COMMANDS.values():
        assert c["response"] is None or c["response"] in dictionary.MESSAGES
