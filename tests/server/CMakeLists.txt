# HTTP/WebSocket tests and jobs tests, each its own binary.
include(http_tests.cmake OPTIONAL)
include(jobs_tests.cmake OPTIONAL)
