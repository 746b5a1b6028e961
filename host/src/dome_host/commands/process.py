"""``dome process SESSION``: run the reflectance pipeline on a stored session."""

from __future__ import annotations


def register(nouns) -> None:
    parser = nouns.add_parser("process", help="fit the skin model to a captured session")
    parser.add_argument("session", help="path of a session folder in the store")
    parser.set_defaults(handler=_process)


def _process(args):
    from dome_host.pipeline import process_session
    return process_session(args.session)
