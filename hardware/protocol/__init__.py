"""Wire protocol between device nodes and backends: Zenoh keys and binary frames."""
