# USB stack, USB/IP model, transports and sensor client tests (issue #7).
selftouch_add_test(test_usb_transport SOURCES transport_registry_test.cpp LIBS selftouch::host_transport)
selftouch_add_test(test_usb_device SOURCES usb_device_test.cpp LIBS selftouch::fw_usb)
