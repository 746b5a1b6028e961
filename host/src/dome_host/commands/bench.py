"""``dome bench``: benchmarks that print ratios against a peer measured in the same run."""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

# verb -> (module, help); each module has ``add_arguments(parser)`` and ``run(args) -> dict``.
BENCHES = {
    "brdf": ("skin_model.bench.brdf", "BRDF fit against per-lumitexel SciPy SLSQP"),
    "edit": ("skin_model.bench.edit", "2048^2 texture transfer against a pyramid round trip"),
    "hdr": ("skin_model.bench.hdr", "HDR merge against OpenCV Debevec and Robertson"),
    "render": ("skin_model.bench.render", "1024^2 render with subsurface against one without, per sample count"),
    "ingest": ("dome_host.bench.ingest", "store ingest against the paper load, the disk, and the frame-rate bound"),
}


def plugin_benches() -> dict:
    """Benches other packages add through the ``dome.benches`` entry points (name -> module), e.g. the
    simulators' trade study, which needs simulated subjects the host itself never imports."""
    found = {}
    for ep in entry_points(group="dome.benches"):
        module = importlib.import_module(ep.value)
        found[ep.name] = (ep.value, (module.__doc__ or ep.name).split("\n")[0].split(": ", 1)[-1])
    return found


def register(nouns) -> None:
    parser = nouns.add_parser("bench", help="benchmarks with ratios against a peer")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    for verb, (module, text) in {**BENCHES, **plugin_benches()}.items():
        sub = verbs.add_parser(verb, help=text)
        importlib.import_module(module).add_arguments(sub)
        sub.set_defaults(handler=_runner(module))


def _runner(module: str):
    def handler(args):
        return importlib.import_module(module).run(args)
    return handler
