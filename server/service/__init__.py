"""`hexroad serve`: the wiring of runtime, REST API, dashboard and rerun; the REST routers; `bench serve`."""
