<?xml version="1.0" encoding="UTF-8" ?>
<!-- Loopback only: one UDPv4 transport allowed on 127.0.0.1, built-in transports (incl. SHM
     and every other interface) off. Used by the tests and `litevla-ros-up`. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="litevla_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
