# tests for system are added by their owners
