"""``dome process SESSION``: the reflectance pipeline and the face model package of a stored session.

SESSION is a session folder or a session uid (or a unique prefix of one) of
the store's catalog.  Results go to a new ``derivatives/<run>/`` folder of
the session, the face model package to ``derivatives/<run>/face_model/``.
"""

from __future__ import annotations

from pathlib import Path

from dome_host.commands.capture import add_store_argument


def register(nouns) -> None:
    parser = nouns.add_parser("process", help="fit the skin model to a captured session; write its face model")
    parser.add_argument("session", help="a session folder, or a session uid (or unique prefix) in the store")
    add_store_argument(parser)
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="Dask scheduler (tcp://host:port) to run the vertex chunks on; "
                             "default: in this process")
    parser.add_argument("--chunk-vertices", type=int, default=4096,
                        help="vertices per chunk of the lumitexel store (default 4096)")
    parser.add_argument("--target-vertices", type=int, default=None,
                        help="Loop-subdivide the scan to about this many vertices (paper: 700k-900k)")
    parser.add_argument("--map-size", type=int, default=2048, help="texture map size (default 2048)")
    parser.set_defaults(handler=_process)


def _session_folder(ref: str, store: Path) -> Path:
    if (Path(ref) / "session.json").exists():
        return Path(ref)
    from dome_host.catalog import Catalog
    catalog = Catalog(store)
    catalog.sync()
    return Path(catalog.find_session(ref)["folder"])


def _process(args):
    from skin_model.pipeline.face_model_run import process_to_face_model
    folder = _session_folder(args.session, args.store)
    summary = process_to_face_model(folder, progress=print, scheduler=args.scheduler,
                                    chunk_vertices=args.chunk_vertices, target_vertices=args.target_vertices,
                                    map_size=args.map_size)
    sub = summary.get("subsurface")
    if sub:
        for site, models in sub["sites"].items():
            print(f"sigma_tr at {site}: " + "; ".join(f"{m} {', '.join(f'{v:.3f}' for v in st)}"
                                                      for m, st in models.items()) + " mm^-1")
        print(f"sigma_tr used ({sub['sigma_tr_source']} average): {', '.join(f'{v:.4f}' for v in sub['sigma_tr'])} mm^-1")
    print(f"results in {summary['output']}; face model in {summary.get('face_model')}")
    return summary
