# Browser end-to-end test: Playwright drives Debian's Chromium against the real
# navcal server (fresh data dir, virtual station) serving the built web UI.
# Needs `npm --prefix tests/e2e ci` and `npm --prefix web ci && npm --prefix web run build`.
add_test(NAME e2e.scale_factor_job COMMAND npm --prefix ${CMAKE_CURRENT_SOURCE_DIR} test)
set_tests_properties(e2e.scale_factor_job PROPERTIES
  ENVIRONMENT "NAVCAL_BIN=$<TARGET_FILE:navcal>;NAVCAL_WEB_ROOT=${CMAKE_SOURCE_DIR}/web/dist"
  LABELS e2e
  TIMEOUT 600
  RUN_SERIAL ON)
