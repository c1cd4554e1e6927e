# tests for server are added by their owners
