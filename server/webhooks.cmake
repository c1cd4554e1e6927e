# Webhooks of navcal::server: the Standard Webhooks protocol (secret, signature,
# URLs), the dispatcher that queues and retries deliveries, and its HTTP client
# (http_post.cpp, the only webhook source that includes Beast).
target_sources(navcal_server PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/webhooks/protocol.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/webhooks/http_post.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/webhooks/dispatcher.cpp
)
