// mq3_reader: an MQ-3 alcohol sensor module on an Arduino Nano/Uno, printed over USB serial in
// oslkit's MQ-3 line protocol (plugins/turtlebot3/protocols/mq3.py):
//
//   $MQ3,<seq>,<adc>,<status>*<cc>\r\n      e.g. $MQ3,417,123,0*31
//
//   seq     0..65535, +1 per sample, wraps; 0 after a reset (the PC counts gaps and restarts)
//   adc     the mean of OVERSAMPLE analogRead() conversions, 0..1023 counts
//   status  0 OK; 1 warming up (PREHEAT_S after power-on not passed); 2 ADC at a rail (0 or
//           1023: module unplugged, shorted or saturated)
//   cc      XOR of the bytes between '$' and '*', two upper-case hex digits
//
// After a reset it prints one comment line, "# oslkit mq3_reader v1 …" (lines starting with '#'
// are not frames). Wiring: module AOUT -> A0, VCC -> 5V, GND -> GND (hardware/README.md).
// Flash with the Arduino IDE, or: arduino-cli compile --fqbn arduino:avr:nano mq3_reader &&
// arduino-cli upload -p /dev/ttyUSB0 --fqbn arduino:avr:nano mq3_reader

const uint8_t SENSOR_PIN = A0;
const unsigned long BAUD = 115200;
const unsigned long PERIOD_MS = 100;   // 10 samples per second
const uint8_t OVERSAMPLE = 8;          // conversions averaged per sample (~0.9 ms)
const unsigned long PREHEAT_S = 120;   // the heater's warm-up after power-on (datasheet: longer
                                       // for a new sensor, see hardware/README.md)
const int ADC_MAX = 1023;

uint16_t seq = 0;
unsigned long next_ms = 0;

void setup() {
  Serial.begin(BAUD);
  analogReference(DEFAULT);            // 5 V on a Nano/Uno: the module's output range
  Serial.print(F("# oslkit mq3_reader v1 pin=A0 rate_hz="));
  Serial.print(1000UL / PERIOD_MS);
  Serial.print(F(" preheat_s="));
  Serial.println(PREHEAT_S);
  next_ms = millis();
}

uint8_t xor_checksum(const char *text) {
  uint8_t cc = 0;
  while (*text) cc ^= (uint8_t)*text++;
  return cc;
}

void loop() {
  // keep a fixed rate from a schedule, not from "now", so that a slow print does not drift it
  if ((long)(millis() - next_ms) < 0) return;
  next_ms += PERIOD_MS;

  uint32_t sum = 0;
  for (uint8_t i = 0; i < OVERSAMPLE; i++) sum += analogRead(SENSOR_PIN);
  int adc = (int)((sum + OVERSAMPLE / 2) / OVERSAMPLE);

  uint8_t status = 0;
  if (adc <= 0 || adc >= ADC_MAX) status = 2;
  else if (millis() / 1000UL < PREHEAT_S) status = 1;

  char body[32];
  snprintf(body, sizeof body, "MQ3,%u,%d,%u", seq, adc, status);
  char line[40];
  snprintf(line, sizeof line, "$%s*%02X\r\n", body, xor_checksum(body));
  Serial.print(line);
  seq++;                               // uint16_t: wraps 65535 -> 0, as the protocol says
}
