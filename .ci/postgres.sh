# Sourced by .ci/run: a throwaway PostgreSQL server on loopback for the tests that need
# one (tests/test_tuning.py: a study shared through PostgreSQL). Installs Debian's
# postgresql if it is missing (idempotent), starts a fresh cluster in a temporary folder
# on a free port as the postgres user, creates a database, exports
# FLEXDIS_TEST_POSTGRES_URL, and stops the server when .ci/run exits.
flexdis_pg_start() {
    if ! ls /usr/lib/postgresql/*/bin/pg_ctl >/dev/null 2>&1; then
        if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
            echo "postgres: not installed and cannot apt-get it here; the PostgreSQL test will be skipped" >&2
            return 0
        fi
        echo "postgres: installing Debian's postgresql" >&2
        DEBIAN_FRONTEND=noninteractive apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null
    fi
    local bin port
    bin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -n 1)
    FLEXDIS_PG_DIR=$(mktemp -d /tmp/flexdis-pg.XXXXXX)
    port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
    local as_pg=()
    if [ "$(id -u)" = 0 ]; then
        chown postgres:postgres "$FLEXDIS_PG_DIR"
        as_pg=(runuser -u postgres --)
    fi
    FLEXDIS_PG_CTL=("${as_pg[@]}" "$bin/pg_ctl" -D "$FLEXDIS_PG_DIR/data")
    "${as_pg[@]}" "$bin/initdb" -D "$FLEXDIS_PG_DIR/data" -A trust -U postgres >/dev/null
    "${FLEXDIS_PG_CTL[@]}" -l "$FLEXDIS_PG_DIR/server.log" -w -o "-h 127.0.0.1 -p $port -k $FLEXDIS_PG_DIR" start >/dev/null
    trap flexdis_pg_stop EXIT
    "${as_pg[@]}" "$bin/createdb" -h 127.0.0.1 -p "$port" -U postgres flexdis_test
    export FLEXDIS_TEST_POSTGRES_URL="postgresql+psycopg2://postgres@127.0.0.1:$port/flexdis_test"
    echo "postgres: server on 127.0.0.1:$port ($("$bin/postgres" --version)), FLEXDIS_TEST_POSTGRES_URL set" >&2
}

flexdis_pg_stop() {
    if [ -n "${FLEXDIS_PG_DIR:-}" ] && [ -d "$FLEXDIS_PG_DIR/data" ]; then
        "${FLEXDIS_PG_CTL[@]}" -m fast -w stop >/dev/null 2>&1 || true
        rm -rf "$FLEXDIS_PG_DIR"
    fi
}

flexdis_pg_start
