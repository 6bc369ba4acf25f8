"""Tests that need a real SocketCAN vcan0 (kernel vcan module): run by tools/vcan_vm.py."""
