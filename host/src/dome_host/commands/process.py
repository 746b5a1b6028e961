"""``dome process SESSION``: run the reflectance pipeline on a stored session."""

from __future__ import annotations


def register(nouns) -> None:
    parser = nouns.add_parser("process", help="fit the skin model to a captured session")
    parser.add_argument("session", help="path of a session folder in the store")
    parser.set_defaults(handler=_process)


def _process(args):
    from skin_model.pipeline.process import process_session
    summary = process_session(args.session, progress=print)
    print(f"results in {summary['output']}")
    return summary
