# Browser end-to-end tests: Playwright drives Debian's Chromium against the real
# navcal server (fresh data dir, virtual station) serving the built web UI.
# Needs `npm --prefix tests/e2e ci` and `npm --prefix web ci && npm --prefix web run build`.
# One CTest test per spec file, so a failure names the page it broke.
foreach(spec scale-factor-job live-plot-1x operator-and-road)
  string(REPLACE "-" "_" name ${spec})
  add_test(NAME e2e.${name} COMMAND npm --prefix ${CMAKE_CURRENT_SOURCE_DIR} test -- ${spec}.spec.ts)
  set_tests_properties(e2e.${name} PROPERTIES
    ENVIRONMENT "NAVCAL_BIN=$<TARGET_FILE:navcal>;NAVCAL_WEB_ROOT=${CMAKE_SOURCE_DIR}/web/dist"
    LABELS e2e
    TIMEOUT 600
    RUN_SERIAL ON)
endforeach()
