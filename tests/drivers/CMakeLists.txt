# tests for drivers are added by their owners
