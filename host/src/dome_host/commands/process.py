"""``dome process SESSION``: run the reflectance pipeline on a stored session."""

from __future__ import annotations


def register(nouns) -> None:
    parser = nouns.add_parser("process", help="fit the skin model to a captured session")
    parser.add_argument("session", help="path of a session folder in the store")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="Dask scheduler (tcp://host:port) to run the vertex chunks on; "
                             "default: in this process")
    parser.add_argument("--chunk-vertices", type=int, default=4096,
                        help="vertices per chunk of the lumitexel store (default 4096)")
    parser.add_argument("--target-vertices", type=int, default=None,
                        help="Loop-subdivide the scan to about this many vertices (paper: 700k-900k)")
    parser.add_argument("--map-size", type=int, default=2048, help="texture map size (default 2048)")
    parser.set_defaults(handler=_process)


def _process(args):
    from skin_model.pipeline.process import process_session
    summary = process_session(args.session, progress=print, scheduler=args.scheduler,
                              chunk_vertices=args.chunk_vertices, target_vertices=args.target_vertices,
                              map_size=args.map_size)
    print(f"results in {summary['output']}")
    return summary
