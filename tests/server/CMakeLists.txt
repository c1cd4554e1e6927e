# HTTP/WebSocket tests, jobs tests and webhook tests, each its own binary.
include(http_tests.cmake OPTIONAL)
include(jobs_tests.cmake OPTIONAL)
include(webhooks_tests.cmake)
