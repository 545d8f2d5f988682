<?xml version="1.0" encoding="UTF-8"?>
<!-- DDS Security governance of the TAU cell network (tools/dds-certs signs it with the cell's CA
     into governance.p7s; every participant of the cell loads the same signed file).
     Only authenticated participants join; every topic needs a grant in the participant's
     permissions to be read or written; discovery, liveliness and samples are encrypted and
     authenticated (AES-GCM), so a participant without a certificate of this CA sees nothing. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <!-- every domain the access-control plugin accepts (0..230) -->
        <id_range><min>0</min><max>230</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <!-- Per submessage and payload below; protecting whole RTPS messages as well would
           encrypt everything twice. -->
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <!-- Heartbeats, acknowledgements and gaps too: a stranger cannot disturb the
               reliable protocol of the command topic. -->
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
