target_sources(navcal_server PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/job_state.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/job_request.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/procedure.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/procedures.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/phases.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/table_procedures.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/appearance.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/simulator_procedures.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/road.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/registers.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/pagination.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/job_service.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/record_export.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/jobs/analysis.cpp
)
