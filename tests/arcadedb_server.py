"""Run ArcadeDB (PyPI ``arcadedb-embedded``) as a local Neo4j-compatible Bolt server, for tests and benchmarks.

    python tests/arcadedb_server.py ROOT_DIR BOLT_PORT HTTP_PORT PASSWORD DATABASE

Binds 127.0.0.1 only, creates DATABASE, prints "ready" on stdout, then serves until killed (it may ignore
SIGTERM: stop it with SIGKILL) or until its parent process goes away. Run it in its own process: the JVM can
crash an interpreter at exit, so it never lives inside pytest.
"""

import os
import sys
import time


def main(root: str, bolt_port: str, http_port: str, password: str, database: str) -> None:
    parent = os.getppid()
    os.makedirs(root, exist_ok=True)
    os.chdir(root)  # ArcadeDB writes ./log relative to the working directory
    import arcadedb_embedded as arcadedb

    server = arcadedb.create_server(
        os.path.join(root, "databases"),
        root_password=password,
        config={
            "host": "127.0.0.1",
            "http_port": int(http_port),
            "server_plugins": "Bolt:com.arcadedb.bolt.BoltProtocolPlugin",
            "bolt_port": int(bolt_port),
        },
    )
    server.start()
    server.create_database(database)
    print("ready", flush=True)
    while os.getppid() == parent:  # an orphaned server (its test run killed) stops by itself
        time.sleep(1)
    os._exit(0)


if __name__ == "__main__":
    main(*sys.argv[1:6])
