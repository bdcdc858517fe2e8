# MQTT against a real mosquitto broker on loopback: every verdict arrives once, in order, across a
# broker restart in the middle of a run (the publisher's file-backed queue holds them meanwhile); QoS 1:
# the one message in flight at the restart may come twice, with the same number.
cell_add_test(test_mqtt_broker SOURCES test_mqtt_broker.cpp LIBS cell_app PkgConfig::MOSQUITTO LABELS integration)
set_tests_properties(test_mqtt_broker PROPERTIES TIMEOUT 180)
