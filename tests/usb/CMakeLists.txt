# USB stack, USB/IP model, transports and sensor client tests (issue #7).
selftouch_add_test(test_usb_transport SOURCES transport_registry_test.cpp LIBS selftouch::host_transport)
selftouch_add_test(test_usb_device SOURCES usb_device_test.cpp LIBS selftouch::fw_usb)
selftouch_add_test(test_usbip_model SOURCES usbip_model_test.cpp LIBS selftouch::fw_sim_usbip)
selftouch_add_test(test_sensor_client SOURCES sensor_client_test.cpp LIBS selftouch::host_sensor)
