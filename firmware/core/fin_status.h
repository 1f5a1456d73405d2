/* Status codes returned by every public firmware function (fin_<module>_<verb>). */
#ifndef FIN_STATUS_H
#define FIN_STATUS_H

typedef enum {
    FIN_OK = 0,
    FIN_ERR_ARG = -1,        /* a NULL pointer or an argument outside its documented range */
    FIN_ERR_NOSPACE = -2,    /* an output buffer is too small */
    FIN_ERR_LENGTH = -3,     /* a payload or frame has the wrong length */
    FIN_ERR_CRC = -4,        /* a frame's CRC does not match */
    FIN_ERR_FRAMING = -5,    /* COBS framing is broken */
    FIN_ERR_TYPE = -6,       /* unknown message type */
    FIN_ERR_STATE = -7,      /* not valid in the current state */
    FIN_ERR_RANGE = -8,      /* a value outside its limits */
    FIN_ERR_IO = -9,         /* a port reported a failure */
    FIN_PENDING = 1          /* not an error: more input is needed */
} fin_status_t;

#endif /* FIN_STATUS_H */
