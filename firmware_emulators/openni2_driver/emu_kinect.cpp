// OpenNI2 driver plugin: an emulated Kinect v1 depth camera, URI emu://kinect.
//
// Frames come from the harness's emulator (firmware_emulators/kinect.py) over a Unix stream socket whose
// path is in $LEAD_HIL_KINECT_SOCKET; the emulator is the server, this driver connects when a depth stream
// starts. The wire format is firmware_emulators/kinect_wire.py's: the driver sends a mode message
// ("EMUM" u32 width, u32 height, u32 fps) on connect and on every mode change, and receives frame messages
// ("EMUF" u32 width, u32 height, u32 frameIndex, u64 timestamp_us, u16 depth_mm[w*h]), all little-endian.
// Mirroring and cropping are done here, on the received sensor image, as a host driver would.
#include <Driver/OniDriverAPI.h>

#include <errno.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <mutex>
#include <new>
#include <thread>
#include <vector>

// ONI_EXPORT_DRIVER uses these two allocation macros from XnOS.h, which Debian does not ship.
#define XN_NEW(type, arg) new type(arg)
#define XN_DELETE(p) delete (p)

namespace {

const char kUri[] = "emu://kinect";
const char kSocketEnv[] = "LEAD_HIL_KINECT_SOCKET";
// Kinect v1 depth camera: 58.5 x 45.6 deg field of view, 10 m ceiling of DEPTH_1_MM values.
const float kHfov = 1.0210176f;
const float kVfov = 0.7958701f;
const int kMaxValue = 10000;
const int kFps = 30;
const uint32_t kMaxPixels = 640 * 480;

OniVideoMode mode(int w, int h) {
    OniVideoMode m;
    m.pixelFormat = ONI_PIXEL_FORMAT_DEPTH_1_MM;
    m.resolutionX = w;
    m.resolutionY = h;
    m.fps = kFps;
    return m;
}

OniVideoMode g_modes[] = {mode(640, 480), mode(320, 240)};
const int kModeCount = sizeof(g_modes) / sizeof(g_modes[0]);

// Moves exactly n bytes through `io` (recv or send), retrying after signals; false once the peer is gone.
template <typename Io> bool transfer_all(uint8_t* p, size_t n, Io io) {
    while (n > 0) {
        ssize_t r = io(p, n);
        if (r <= 0) {
            if (r < 0 && errno == EINTR) continue;
            return false;
        }
        p += r;
        n -= static_cast<size_t>(r);
    }
    return true;
}

bool read_exact(int fd, void* buf, size_t n) {
    return transfer_all(static_cast<uint8_t*>(buf), n, [fd](uint8_t* p, size_t k) { return recv(fd, p, k, 0); });
}

bool write_all(int fd, const uint8_t* buf, size_t n) {
    return transfer_all(const_cast<uint8_t*>(buf), n,
                        [fd](uint8_t* p, size_t k) { return send(fd, p, k, MSG_NOSIGNAL); });
}

// What the receiving thread has to say goes to stderr, never to OpenNI2's error logger: the logger keeps a
// buffer per calling thread (read only by that thread's oniGetExtendedError, so nobody would see it), and
// a thread that logs once and then ends is probed later with pthread_kill(id, 0) by the next thread that
// enters OpenNI2 for the first time, which touches the ended thread's freed descriptor (SIGSEGV).
void note(const char* format, ...) __attribute__((format(printf, 1, 2)));
void note(const char* format, ...) {
    va_list args;
    va_start(args, format);
    fputs("emu://kinect: ", stderr);
    vfprintf(stderr, format, args);
    fputc('\n', stderr);
    va_end(args);
}

uint32_t le32(const uint8_t* p) { return p[0] | p[1] << 8 | p[2] << 16 | static_cast<uint32_t>(p[3]) << 24; }

uint64_t le64(const uint8_t* p) { return le32(p) | static_cast<uint64_t>(le32(p + 4)) << 32; }

void put32(uint8_t* p, uint32_t v) {
    for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}

class DepthStream : public oni::driver::StreamBase {
public:
    explicit DepthStream(oni::driver::DriverServices& log) : m_log(log), m_mode(g_modes[0]) {
        m_crop.enabled = 0;
        m_crop.originX = m_crop.originY = m_crop.width = m_crop.height = 0;
    }
    ~DepthStream() { stop(); }

    OniStatus start() {
        const char* path = getenv(kSocketEnv);
        if (path == NULL || strlen(path) >= sizeof(sockaddr_un().sun_path)) {
            m_log.errorLoggerAppend("emu://kinect: set %s to the emulator's socket path", kSocketEnv);
            return ONI_STATUS_ERROR;
        }
        int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        sockaddr_un addr;
        memset(&addr, 0, sizeof(addr));
        addr.sun_family = AF_UNIX;
        strcpy(addr.sun_path, path);
        if (fd < 0 || connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
            m_log.errorLoggerAppend("emu://kinect: cannot connect to %s: %s", path, strerror(errno));
            if (fd >= 0) close(fd);
            return ONI_STATUS_ERROR;
        }
        m_fd = fd;
        if (!send_mode()) {
            close(fd);
            m_fd = -1;
            return ONI_STATUS_ERROR;
        }
        m_running = true;
        m_thread = std::thread(&DepthStream::receive, this);
        return ONI_STATUS_OK;
    }

    void stop() {
        if (!m_running.exchange(false)) return;
        shutdown(m_fd, SHUT_RDWR);
        m_thread.join();
        close(m_fd);
        m_fd = -1;
    }

    OniBool isPropertySupported(int id) {
        switch (id) {
        case ONI_STREAM_PROPERTY_VIDEO_MODE: case ONI_STREAM_PROPERTY_CROPPING:
        case ONI_STREAM_PROPERTY_MIRRORING: case ONI_STREAM_PROPERTY_HORIZONTAL_FOV:
        case ONI_STREAM_PROPERTY_VERTICAL_FOV: case ONI_STREAM_PROPERTY_MAX_VALUE:
        case ONI_STREAM_PROPERTY_MIN_VALUE: case ONI_STREAM_PROPERTY_STRIDE:
            return TRUE;
        default:
            return FALSE;
        }
    }

    OniStatus getProperty(int id, void* data, int* size) {
        std::lock_guard<std::mutex> lock(m_mutex);
        switch (id) {
        case ONI_STREAM_PROPERTY_VIDEO_MODE: return put(data, size, m_mode);
        case ONI_STREAM_PROPERTY_CROPPING: return put(data, size, m_crop);
        case ONI_STREAM_PROPERTY_MIRRORING: return put(data, size, static_cast<OniBool>(m_mirror));
        case ONI_STREAM_PROPERTY_HORIZONTAL_FOV: return put(data, size, kHfov);
        case ONI_STREAM_PROPERTY_VERTICAL_FOV: return put(data, size, kVfov);
        case ONI_STREAM_PROPERTY_MAX_VALUE: return put(data, size, kMaxValue);
        case ONI_STREAM_PROPERTY_MIN_VALUE: return put(data, size, 0);
        case ONI_STREAM_PROPERTY_STRIDE:
            return put(data, size, static_cast<int>((m_crop.enabled ? m_crop.width : m_mode.resolutionX) * 2));
        default: return ONI_STATUS_NOT_SUPPORTED;
        }
    }

    OniStatus setProperty(int id, const void* data, int size) {
        if (id == ONI_STREAM_PROPERTY_VIDEO_MODE) {
            if (size != sizeof(OniVideoMode)) return ONI_STATUS_BAD_PARAMETER;
            const OniVideoMode* m = static_cast<const OniVideoMode*>(data);
            for (int i = 0; i < kModeCount; ++i) {
                const OniVideoMode& s = g_modes[i];
                if (m->pixelFormat == s.pixelFormat && m->resolutionX == s.resolutionX &&
                    m->resolutionY == s.resolutionY && m->fps == s.fps) {
                    {
                        std::lock_guard<std::mutex> lock(m_mutex);
                        m_mode = s;
                        m_crop.enabled = 0;
                    }
                    raisePropertyChanged(id, &s, sizeof(s));
                    if (m_running && !send_mode()) return ONI_STATUS_ERROR;
                    return ONI_STATUS_OK;
                }
            }
            m_log.errorLoggerAppend("emu://kinect: unsupported video mode %dx%d@%d format %d", m->resolutionX,
                                    m->resolutionY, m->fps, m->pixelFormat);
            return ONI_STATUS_NOT_SUPPORTED;
        }
        if (id == ONI_STREAM_PROPERTY_CROPPING) {
            if (size != sizeof(OniCropping)) return ONI_STATUS_BAD_PARAMETER;
            OniCropping c = *static_cast<const OniCropping*>(data);
            std::lock_guard<std::mutex> lock(m_mutex);
            if (c.enabled && (c.originX < 0 || c.originY < 0 || c.width <= 0 || c.height <= 0 ||
                              c.originX + c.width > m_mode.resolutionX ||
                              c.originY + c.height > m_mode.resolutionY)) {
                m_log.errorLoggerAppend("emu://kinect: cropping window outside the %dx%d image",
                                        m_mode.resolutionX, m_mode.resolutionY);
                return ONI_STATUS_BAD_PARAMETER;
            }
            if (!c.enabled) c.originX = c.originY = c.width = c.height = 0;
            m_crop = c;
            return ONI_STATUS_OK;
        }
        if (id == ONI_STREAM_PROPERTY_MIRRORING) {
            if (size != sizeof(OniBool)) return ONI_STATUS_BAD_PARAMETER;
            std::lock_guard<std::mutex> lock(m_mutex);
            m_mirror = *static_cast<const OniBool*>(data) != 0;
            return ONI_STATUS_OK;
        }
        return ONI_STATUS_NOT_SUPPORTED;
    }

    int getRequiredFrameSize() { return static_cast<int>(kMaxPixels * 2); }

private:
    template <typename T> static OniStatus put(void* data, int* size, const T& value) {
        if (*size < static_cast<int>(sizeof(T))) return ONI_STATUS_BAD_PARAMETER;
        memcpy(data, &value, sizeof(T));
        *size = sizeof(T);
        return ONI_STATUS_OK;
    }

    bool send_mode() {
        uint8_t msg[16] = {'E', 'M', 'U', 'M'};
        {
            std::lock_guard<std::mutex> lock(m_mutex);
            put32(msg + 4, m_mode.resolutionX);
            put32(msg + 8, m_mode.resolutionY);
            put32(msg + 12, m_mode.fps);
        }
        std::lock_guard<std::mutex> lock(m_send);
        return write_all(m_fd, msg, sizeof(msg));
    }

    // Reads frame messages until the socket closes; resynchronises on the magic after garbage.
    void receive() {
        std::vector<uint16_t> pixels;
        uint8_t head[24];
        size_t have = 0, skipped = 0;
        while (m_running) {
            if (!read_exact(m_fd, head + have, sizeof(head) - have)) break;
            uint32_t w = le32(head + 4), h = le32(head + 8), index = le32(head + 12);
            uint64_t ts = le64(head + 16);
            // Not a frame header (garbage, or a false magic with an impossible size): slide one byte on.
            if (memcmp(head, "EMUF", 4) != 0 || w == 0 || h == 0 || w > 640 || h > 480) {
                memmove(head, head + 1, sizeof(head) - 1);
                have = sizeof(head) - 1;
                ++skipped;
                continue;
            }
            if (skipped) {
                note("skipped %zu bytes of garbage before a frame", skipped);
                skipped = 0;
            }
            have = 0;
            pixels.resize(w * h);
            if (!read_exact(m_fd, pixels.data(), w * h * 2)) break;
            deliver(pixels, w, h, index, ts);
        }
        if (m_running) note("the emulator closed the socket");
    }

    void deliver(const std::vector<uint16_t>& pixels, uint32_t w, uint32_t h, uint32_t index, uint64_t ts) {
        OniVideoMode m;
        OniCropping c;
        bool mirror;
        {
            std::lock_guard<std::mutex> lock(m_mutex);
            m = m_mode;
            c = m_crop;
            mirror = m_mirror;
        }
        if (static_cast<int>(w) != m.resolutionX || static_cast<int>(h) != m.resolutionY) return;  // stale mode
        int x0 = c.enabled ? c.originX : 0, y0 = c.enabled ? c.originY : 0;
        int cw = c.enabled ? c.width : m.resolutionX, ch = c.enabled ? c.height : m.resolutionY;
        OniFrame* frame = getServices().acquireFrame();
        if (frame == NULL) return;
        uint16_t* out = static_cast<uint16_t*>(frame->data);
        for (int y = 0; y < ch; ++y) {
            const uint16_t* row = pixels.data() + static_cast<size_t>(y0 + y) * w;
            for (int x = 0; x < cw; ++x) {
                int sx = mirror ? static_cast<int>(w) - 1 - (x0 + x) : x0 + x;
                out[y * cw + x] = row[sx];
            }
        }
        frame->dataSize = cw * ch * 2;
        frame->sensorType = ONI_SENSOR_DEPTH;
        frame->timestamp = ts;
        frame->frameIndex = static_cast<int>(index);
        frame->width = cw;
        frame->height = ch;
        frame->videoMode = m;
        frame->croppingEnabled = c.enabled ? TRUE : FALSE;
        frame->cropOriginX = x0;
        frame->cropOriginY = y0;
        frame->stride = cw * 2;
        raiseNewFrame(frame);
        getServices().releaseFrame(frame);
    }

    oni::driver::DriverServices& m_log;
    std::mutex m_mutex;  // guards mode, crop, mirror
    std::mutex m_send;
    OniVideoMode m_mode;
    OniCropping m_crop;
    bool m_mirror = false;
    int m_fd = -1;
    std::atomic<bool> m_running{false};
    std::thread m_thread;
};

class Device : public oni::driver::DeviceBase {
public:
    explicit Device(oni::driver::DriverServices& log) : m_log(log) {
        m_sensor.sensorType = ONI_SENSOR_DEPTH;
        m_sensor.numSupportedVideoModes = kModeCount;
        m_sensor.pSupportedVideoModes = g_modes;
    }

    OniStatus getSensorInfoList(OniSensorInfo** infos, int* count) {
        *infos = &m_sensor;
        *count = 1;
        return ONI_STATUS_OK;
    }

    oni::driver::StreamBase* createStream(OniSensorType type) {
        if (type != ONI_SENSOR_DEPTH) return NULL;
        return new (std::nothrow) DepthStream(m_log);
    }

    void destroyStream(oni::driver::StreamBase* stream) { delete stream; }

private:
    oni::driver::DriverServices& m_log;
    OniSensorInfo m_sensor;
};

class Driver : public oni::driver::DriverBase {
public:
    explicit Driver(OniDriverServices* services) : DriverBase(services) {
        memset(&m_info, 0, sizeof(m_info));
        strcpy(m_info.uri, kUri);
        strcpy(m_info.vendor, "Microsoft");
        strcpy(m_info.name, "Kinect v1 (lead-hil emulator)");
        m_info.usbVendorId = 0x045e;
        m_info.usbProductId = 0x02ae;
    }

    OniStatus initialize(oni::driver::DeviceConnectedCallback connected,
                         oni::driver::DeviceDisconnectedCallback disconnected,
                         oni::driver::DeviceStateChangedCallback changed, void* cookie) {
        DriverBase::initialize(connected, disconnected, changed, cookie);
        deviceConnected(&m_info);
        return ONI_STATUS_OK;
    }

    OniStatus tryDevice(const char* uri) { return strcmp(uri, kUri) == 0 ? ONI_STATUS_OK : ONI_STATUS_ERROR; }

    oni::driver::DeviceBase* deviceOpen(const char* uri, const char* /*mode*/) {
        if (strcmp(uri, kUri) != 0) return NULL;
        return new (std::nothrow) Device(getServices());
    }

    void deviceClose(oni::driver::DeviceBase* device) { delete device; }

    void shutdown() {}

private:
    OniDeviceInfo m_info;
};

}  // namespace

ONI_EXPORT_DRIVER(Driver)
